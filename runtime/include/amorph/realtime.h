// Real-time annotations.
//
// AMORPH_NONBLOCKING marks a function that must not allocate, lock, make system calls or throw:
// the hot path (Session::act and everything it calls). In the RealtimeSanitizer build
// (-DAMORPH_RTSAN=ON, clang >= 20, -fsanitize=realtime) it becomes [[clang::nonblocking]], and the
// sanitizer aborts the test if such a function reaches malloc, a mutex or a system call. Elsewhere
// it expands to nothing; the counting-allocator test (tests/runtime/no_alloc_test.cpp) then
// checks the allocation half of the promise on every build.
#pragma once

#if defined(AMORPH_RTSAN) && defined(__clang__)
#define AMORPH_NONBLOCKING [[clang::nonblocking]]
#else
#define AMORPH_NONBLOCKING
#endif
