// Time and CPU placement for latency measurements and real-time threads: the one place the
// project reads the monotonic clock and pins threads.
//
// monotonic_ns() reads CLOCK_MONOTONIC through the vDSO (no system call): real-time safe.
// pin_this_thread() is a system call: start-up only.
#pragma once

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <cstdint>

namespace amorph {

// [ns] CLOCK_MONOTONIC.
inline int64_t monotonic_ns() noexcept {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// [us] CLOCK_MONOTONIC, as a double (for latency samples).
inline double monotonic_us() noexcept { return static_cast<double>(monotonic_ns()) * 1e-3; }

// Pins the calling thread to one CPU; false when that CPU is not available to this process.
inline bool pin_this_thread(int cpu) noexcept {
  if (cpu < 0 || cpu >= CPU_SETSIZE) return false;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

}  // namespace amorph
