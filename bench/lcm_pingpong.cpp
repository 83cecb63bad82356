// lcm_pingpong: the LCM transport's own round trip, without a policy: the floor under
// `amorph sim`'s rtt numbers. One process echoes (--echo), the other publishes a message of
// --bytes on AMORPH_BENCH_PING at --rate and times the 64-byte echo on AMORPH_BENCH_PONG.
// Run both inside a network namespace (bench/lcm_roundtrip.sh does); udpm with ttl=0 only.
//
//   lcm_pingpong --echo [--url URL] [--cpu C]
//   lcm_pingpong [--url URL] [--count N] [--bytes B] [--rate HZ] [--warmup W] [--cpu C] [--json]
#include <poll.h>
#include <sched.h>
#include <time.h>

#include <cstdio>
#include <cstring>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "amorph/clock.h"
#include "amorph/node/messages.h"  // kDefaultLcmUrl
#include "args.h"
#include "json.h"
#include "percentiles.h"

namespace {

struct Echo {
  lcm::LCM* lcm;
  uint8_t reply[64] = {};
  void on_ping(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    std::memcpy(reply, rbuf->data, std::min<size_t>(sizeof reply, rbuf->data_size));
    lcm->publish("AMORPH_BENCH_PONG", reply, sizeof reply);
  }
};

struct Ping {
  uint64_t expected = 0;
  bool got = false;
  void on_pong(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    uint64_t id = 0;
    if (rbuf->data_size >= sizeof id) std::memcpy(&id, rbuf->data, sizeof id);
    if (id == expected) got = true;
  }
};

}  // namespace

int main(int argc, char** argv) {
  amorph::cli::ArgParser args("lcm_pingpong",
                              "LCM round trip without a policy: --echo on one side, the timer "
                              "on the other.");
  args.option("--url", "URL", "LCM provider", amorph::node::kDefaultLcmUrl);
  args.option("--count", "N", "timed round trips", "20000");
  args.option("--warmup", "W", "untimed round trips first", "500");
  args.option("--bytes", "B", "ping size (an observation of 7 limbs x 19 is 580 bytes)", "580");
  args.option("--rate", "HZ", "pings per second (0: back to back)", "500");
  args.option("--cpu", "C", "pin to CPU C (-1: do not pin)", "-1");
  args.flag("--echo", "echo pings until killed");
  args.flag("--json", "one JSON line");
  if (!args.parse(argc, argv)) return args.exit_code();
  const long long count = args.integer("--count"), warmup = args.integer("--warmup");
  const long long bytes = args.integer("--bytes"), cpu = args.integer("--cpu");
  const double rate = args.number("--rate");
  if (args.failed()) return 2;
  if (bytes < 8 || bytes > 60000) return args.usage_error("--bytes must be in 8..60000");
  if (cpu >= 0) amorph::pin_this_thread(static_cast<int>(cpu));
  lcm::LCM lcm(args.str("--url"));
  if (!lcm.good()) {
    std::fprintf(stderr, "lcm_pingpong: LCM did not start on %s\n", args.str("--url").c_str());
    return 1;
  }
  if (args.set("--echo")) {
    Echo e{&lcm};
    lcm.subscribe("AMORPH_BENCH_PING", &Echo::on_ping, &e);
    while (lcm.handle() == 0) {
    }
    return 0;
  }
  Ping p;
  lcm.subscribe("AMORPH_BENCH_PONG", &Ping::on_pong, &p);
  std::vector<uint8_t> msg(static_cast<size_t>(bytes), 0x5a);
  std::vector<double> rtt;
  rtt.reserve(static_cast<size_t>(count));
  const int64_t period = rate > 0 ? static_cast<int64_t>(1e9 / rate) : 0;
  int64_t next = amorph::monotonic_ns();
  long long lost = 0;
  pollfd fd{lcm.getFileno(), POLLIN, 0};
  for (long long i = 0; i < warmup + count; ++i) {
    if (period) {  // sleep, not spin: the echo side needs the other core
      timespec at{static_cast<time_t>(next / 1'000'000'000), static_cast<long>(next % 1'000'000'000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, nullptr);
      next += period;
    }
    p.expected = static_cast<uint64_t>(i) + 1;
    p.got = false;
    std::memcpy(msg.data(), &p.expected, sizeof p.expected);
    const int64_t t0 = amorph::monotonic_ns();
    lcm.publish("AMORPH_BENCH_PING", msg.data(), static_cast<unsigned>(msg.size()));
    while (!p.got) {
      if (poll(&fd, 1, 100) <= 0) break;  // 100 ms: counted lost
      lcm.handle();
    }
    const int64_t t1 = amorph::monotonic_ns();
    if (!p.got) ++lost;
    else if (i >= warmup) rtt.push_back((t1 - t0) * 1e-3);
  }
  const amorph::cli::Percentiles q = amorph::cli::percentiles(rtt);
  if (args.set("--json")) {
    amorph::cli::Json j;
    j.begin_object().field("bytes", bytes).field("rate_hz", rate).field("count", q.count);
    j.field("lost", lost).field("p50_us", q.p50).field("p99_us", q.p99);
    j.field("p999_us", q.p999).field("max_us", q.max).end_object();
    std::printf("%s\n", j.str().c_str());
  } else {
    std::printf("%lld-byte ping, 64-byte echo, %.0f Hz: p50 %.1f us  p99 %.1f  p99.9 %.1f  max %.1f"
                "  (%zu timed, %lld lost)\n",
                bytes, rate, q.p50, q.p99, q.p999, q.max, q.count, lost);
  }
  return 0;
}
