#include "amorph/nn/team.h"

#include "amorph/clock.h"

#include <stdexcept>
#include <string>

namespace amorph::nn {

namespace {
int checked_threads(int threads) {
  if (threads < 1 || threads > 256)
    throw std::invalid_argument("WorkerTeam: threads = " + std::to_string(threads) +
                                ", must be in 1..256");
  return threads;
}
}  // namespace

WorkerTeam::WorkerTeam(int threads, std::vector<int> cpus)
    : threads_(checked_threads(threads)), barrier_(threads) {
  for (int i = 1; i < threads_; ++i)
    workers_.emplace_back([this, i, cpu = cpus.empty() ? -1 : cpus[i % cpus.size()]] {
      if (cpu >= 0) pin_this_thread(cpu);
      worker(i);
    });
}

WorkerTeam::~WorkerTeam() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void WorkerTeam::run_job(void (*call)(void*, int), void* fn) {
  if (threads_ == 1) {
    call(fn, 0);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    call_ = call;
    fn_ = fn;
    running_ = threads_ - 1;
    ++generation_;
  }
  start_.notify_all();
  call(fn, 0);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return running_ == 0; });
}

void WorkerTeam::worker(int index) {
  long seen = 0;
  for (;;) {
    void (*call)(void*, int);
    void* fn;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      call = call_;
      fn = fn_;
    }
    call(fn, index);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--running_ == 0) done_.notify_one();
    }
  }
}

}  // namespace amorph::nn
