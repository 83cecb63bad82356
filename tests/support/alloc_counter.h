// A counting allocator hook for no-allocation proofs: include it in exactly one source file of a
// test executable (it replaces the program's operator new/delete and, outside the
// RealtimeSanitizer build, malloc and friends); allocations are counted while an AllocCounter
// is alive.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

namespace amorph::testing {
inline std::atomic<bool> g_alloc_armed{false};
inline std::atomic<long> g_allocations{0};
inline void note_allocation() {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
}

// Counts allocations from construction to destruction (not nestable).
struct AllocCounter {
  AllocCounter() { g_allocations = 0; g_alloc_armed = true; }
  ~AllocCounter() { g_alloc_armed = false; }
  long count() const { return g_allocations.load(); }
};
}  // namespace amorph::testing

#ifndef AMORPH_RTSAN
// Interpose the C allocator: glibc lets the executable define these; __libc_* are the real ones.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
void* malloc(size_t n) { amorph::testing::note_allocation(); return __libc_malloc(n); }
void* calloc(size_t a, size_t b) { amorph::testing::note_allocation(); return __libc_calloc(a, b); }
void* realloc(void* p, size_t n) { amorph::testing::note_allocation(); return __libc_realloc(p, n); }
void free(void* p) { __libc_free(p); }
void* aligned_alloc(size_t al, size_t n) {
  amorph::testing::note_allocation();
  return __libc_memalign(al, n);
}
void* memalign(size_t al, size_t n) { amorph::testing::note_allocation(); return __libc_memalign(al, n); }
int posix_memalign(void** out, size_t al, size_t n) {
  amorph::testing::note_allocation();
  *out = __libc_memalign(al, n);
  return *out ? 0 : 12;
}
}
#endif

void* operator new(size_t n) {
  amorph::testing::note_allocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
