// A counting allocator hook for the LCM tests: operator new and the C allocator (malloc, calloc,
// realloc, the aligned ones) count while armed. Include it in exactly one file of a test
// executable: it defines the global allocation functions. Same technique as
// tests/runtime/no_alloc_test.cpp (glibc lets the executable interpose malloc; __libc_* are the
// real ones).
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

namespace amorph::testing {
inline std::atomic<bool> g_alloc_armed{false};
inline std::atomic<long> g_alloc_count{0};
inline void note_allocation() {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1);
}
// Counts allocations on every thread from construction to destruction.
struct ArmedAllocations {
  ArmedAllocations() {
    g_alloc_count = 0;
    g_alloc_armed = true;
  }
  ~ArmedAllocations() { g_alloc_armed = false; }
  long count() const { return g_alloc_count.load(); }
};
}  // namespace amorph::testing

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
