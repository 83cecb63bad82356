#include "amorph/sim/step_pool.h"

#include <poll.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "amorph/clock.h"

#if defined(AMORPH_RTSAN) && defined(__clang__)
#include <sanitizer/rtsan_interface.h>
#endif

namespace amorph::sim {

#if defined(AMORPH_RTSAN) && defined(__clang__)
StepPool::SystemCall::SystemCall() noexcept { __rtsan_disable(); }
StepPool::SystemCall::~SystemCall() { __rtsan_enable(); }
#else
StepPool::SystemCall::SystemCall() noexcept = default;
StepPool::SystemCall::~SystemCall() = default;
#endif

int StepPool::available_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
  return std::max(1, CPU_COUNT(&set));
}

std::vector<int> StepPool::cpus_from(int first_cpu, int threads) {
  std::vector<int> out;
  if (first_cpu < 0 || threads < 1) return out;
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> allowed;
  if (sched_getaffinity(0, sizeof set, &set) == 0)
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &set)) allowed.push_back(c);
  if (allowed.empty()) allowed.push_back(first_cpu);
  // Start at the first allowed CPU at or after first_cpu (wrapping to the lowest).
  const auto at = std::lower_bound(allowed.begin(), allowed.end(), first_cpu);
  std::rotate(allowed.begin(), at == allowed.end() ? allowed.begin() : at, allowed.end());
  for (int i = 0; i < threads; ++i) out.push_back(allowed[static_cast<size_t>(i) % allowed.size()]);
  return out;
}

StepPoolResult StepPool::create(const std::vector<double>& costs, int threads,
                                std::vector<int> cpus, Work* work) {
  StepPoolResult r;
  if (threads < 1 || threads > kMaxThreads) {
    r.error = "threads = " + std::to_string(threads) + ", must be in 1.." +
              std::to_string(kMaxThreads);
    return r;
  }
  if (!cpus.empty() && cpus.size() != static_cast<size_t>(threads)) {
    r.error = "cpus: " + std::to_string(cpus.size()) + " given for " + std::to_string(threads) +
              " threads";
    return r;
  }
  for (double c : costs)
    if (!(c > 0) || !std::isfinite(c)) {
      r.error = "every robot's cost estimate must be a positive number";
      return r;
    }
  if (!work) {
    r.error = "no work";
    return r;
  }
  std::unique_ptr<StepPool> p(new StepPool());
  p->threads_ = threads;
  p->work_ = work;
  p->cpus_ = std::move(cpus);
  p->shares_.resize(static_cast<size_t>(threads));
  p->thread_of_.assign(costs.size(), 0);
  // Longest first, each to the least-loaded thread: within 4/3 of the best split (Graham's LPT
  // bound), and good in practice for a few dozen robots of a few kinds.
  std::vector<int> order(costs.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return costs[static_cast<size_t>(a)] > costs[static_cast<size_t>(b)]; });
  std::vector<double> load(static_cast<size_t>(threads), 0.0);
  for (int robot : order) {
    const size_t t = static_cast<size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    load[t] += costs[static_cast<size_t>(robot)];
    p->thread_of_[static_cast<size_t>(robot)] = static_cast<int>(t);
  }
  for (size_t robot = 0; robot < costs.size(); ++robot)
    p->shares_[static_cast<size_t>(p->thread_of_[robot])].push_back(static_cast<int>(robot));
  p->per_thread_.reset(new PerThread[static_cast<size_t>(threads)]);
  p->done_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (p->done_fd_ < 0) {
    r.error = std::string("eventfd: ") + std::strerror(errno);
    return r;
  }
  try {
    for (int i = 1; i < threads; ++i) p->workers_.emplace_back([raw = p.get(), i] { raw->worker(i); });
  } catch (const std::system_error& e) {
    r.error = std::string("cannot start a stepping thread: ") + e.what();
    return r;  // the destructor stops and joins the ones that started
  }
  r.pool = std::move(p);
  return r;
}

StepPool::~StepPool() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_release);
  generation_.notify_all();
  for (std::thread& t : workers_) t.join();
  if (done_fd_ >= 0) ::close(done_fd_);
}

bool StepPool::pinned(int thread) const {
  return per_thread_[static_cast<size_t>(thread)].pinned.load(std::memory_order_relaxed);
}

void StepPool::worker(int thread) {
  if (!cpus_.empty())
    per_thread_[static_cast<size_t>(thread)].pinned.store(
        pin_this_thread(cpus_[static_cast<size_t>(thread)]), std::memory_order_relaxed);
  uint32_t seen = 0;
  for (;;) {
    generation_.wait(seen, std::memory_order_acquire);
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    run_share(thread);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      // The last one of the tick: tell the owner, who may be in poll() on its sockets too.
      const uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = ::write(done_fd_, &one, sizeof one);
    }
  }
}

void StepPool::begin_tick(int64_t tick) noexcept {
  tick_ = tick;
  begun_ns_ = monotonic_ns();
  pending_.store(threads_, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);  // publishes tick_ and pending_
  if (threads_ > 1) generation_.notify_all();
}

void StepPool::run_share(int thread) noexcept {
  PerThread& me = per_thread_[static_cast<size_t>(thread)];
  me.start_ns = monotonic_ns();
  const int64_t tick = tick_;
  for (int robot : shares_[static_cast<size_t>(thread)]) work_->step(thread, robot, tick);
  me.end_ns = monotonic_ns();
}

void StepPool::run_own_share() noexcept {
  run_share(0);
  // The owner finishing last needs no signal: it knows.
  pending_.fetch_sub(1, std::memory_order_acq_rel);
}

void StepPool::clear_done() noexcept {
  uint64_t count = 0;
  [[maybe_unused]] const ssize_t n = ::read(done_fd_, &count, sizeof count);
}

void StepPool::wait() noexcept {
  pollfd p{done_fd_, POLLIN, 0};
  while (!finished()) {
    if (::poll(&p, 1, -1) > 0) clear_done();
  }
}

TickTiming StepPool::tick_timing() const noexcept {
  TickTiming t;
  t.begun_ns = begun_ns_;
  t.latest_start_ns = t.latest_end_ns = begun_ns_;
  for (int i = 0; i < threads_; ++i) {
    const PerThread& p = per_thread_[static_cast<size_t>(i)];
    t.latest_start_ns = std::max(t.latest_start_ns, p.start_ns);
    t.latest_end_ns = std::max(t.latest_end_ns, p.end_ns);
  }
  return t;
}

}  // namespace amorph::sim
