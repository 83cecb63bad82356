// A training step allocates nothing in steady state: a counting allocator (operator new and the C
// allocator, on every thread) armed around Td3Learner::iteration for the paper networks at the
// paper batch, with 1 and 2 threads, and across a change of limb count (a new morphology).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>

#include "amorph/nn/td3_update.h"

namespace {
std::atomic<bool> g_armed{false};
std::atomic<long> g_allocations{0};
void note_allocation() {
  if (g_armed.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
}
}  // namespace

// Interpose the C allocator: glibc lets the executable define these; __libc_* are the real ones.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
void* malloc(size_t n) { note_allocation(); return __libc_malloc(n); }
void* calloc(size_t a, size_t b) { note_allocation(); return __libc_calloc(a, b); }
void* realloc(void* p, size_t n) { note_allocation(); return __libc_realloc(p, n); }
void free(void* p) { __libc_free(p); }
void* aligned_alloc(size_t al, size_t n) { note_allocation(); return __libc_memalign(al, n); }
void* memalign(size_t al, size_t n) { note_allocation(); return __libc_memalign(al, n); }
int posix_memalign(void** out, size_t al, size_t n) {
  note_allocation();
  *out = __libc_memalign(al, n);
  return *out ? 0 : 12;
}
}

void* operator new(size_t n) {
  note_allocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
// AlignedBuffer uses the aligned forms.
void* operator new(size_t n, std::align_val_t al) {
  note_allocation();
  if (void* p = __libc_memalign(static_cast<size_t>(al), n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }

namespace amorph::nn {
namespace {

struct Armed {
  Armed() { g_allocations = 0; g_armed = true; }
  ~Armed() { g_armed = false; }
  long count() const { return g_allocations.load(); }
};

TEST(NoAlloc, CountingHookSeesAllocations) {
  Armed armed;
  void* p = std::malloc(16);
  std::free(p);
  AlignedBuffer<float> b(8);
  asm volatile("" : : "r"(p), "r"(b.data()) : "memory");
  EXPECT_GE(armed.count(), 2);
}

TEST(NoAlloc, Td3IterationAtThePaperSize) {
  const int B = 100, L = 7, S = 19;
  std::mt19937_64 rng(1);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> state(B * L * S), next_state(B * L * S), action(B * L), reward(B),
      not_done(B, 1.0f), noise(B * L);
  for (auto* v : {&state, &next_state, &action, &reward})
    for (float& x : *v) x = g(rng);
  for (int threads : {1, 2}) {
    Td3Learner learner(paper_actor_config(), {}, 3, B, L, threads);
    for (const int limbs : {7, 3}) {
      Td3Batch batch{state.data(), action.data(), reward.data(), not_done.data(),
                     next_state.data(), noise.data(), B, limbs};
      learner.iteration(batch, 0);  // warm-up: first touches of every buffer
      learner.iteration(batch, 1);
      Armed armed;
      for (int it = 2; it < 6; ++it) {
        draw_smoothing_noise(noise.data(), B * limbs, 0.2, 0.5, rng);
        learner.iteration(batch, it);
      }
      EXPECT_EQ(armed.count(), 0) << threads << " thread(s), " << limbs << " limbs";
    }
  }
}

}  // namespace
}  // namespace amorph::nn
