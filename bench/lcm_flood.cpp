// lcm_flood: a hostile sender for the LCM benchmark. Publishes --rate messages per second on
// --channel for --seconds, in bursts of one millisecond's worth, then prints how many it sent.
// Run it inside a network namespace beside amorph serve and amorph sim (bench/lcm_roundtrip.sh
// --flood does); udpm with ttl=0 only.
//
//   lcm_flood [--url URL] [--rate N] [--seconds S] [--channel CH] [--kind garbage|forged]
//             [--robots R] [--cpu C]
//
// garbage: random bytes of random length (16..600), the cheapest thing to send and to refuse.
// forged:  well-formed observation_t of 7 limbs x 19 features for the robot ids 0..R-1 (the
//          real robots' ids in the benchmark), each under a random incarnation and with a random
//          mac: what an attacker who knows the format but not the key sends. Refused as
//          unannounced (no key) or bad_mac (with one), after the full shape checks.
#include <time.h>

#include <cstdio>
#include <random>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "amorph/clock.h"
#include "amorph/node/messages.h"
#include "args.h"

int main(int argc, char** argv) {
  amorph::cli::ArgParser args("lcm_flood", "Flood an LCM channel with garbage or forged messages.");
  args.option("--url", "URL", "LCM provider", amorph::node::kDefaultLcmUrl);
  args.option("--rate", "N", "messages per second", "50000");
  args.option("--seconds", "S", "how long", "10");
  args.option("--channel", "CH", "the channel", amorph::node::kObservationChannel);
  args.option("--kind", "K", "garbage or forged", "garbage");
  args.option("--robots", "R", "forged: robot ids 0..R-1", "16");
  args.option("--cpu", "C", "pin to CPU C (-1: do not pin)", "-1");
  if (!args.parse(argc, argv)) return args.exit_code();
  const double rate = args.number("--rate"), seconds = args.number("--seconds");
  const std::string channel = args.str("--channel"), kind = args.str("--kind");
  const long long robots = args.integer("--robots"), cpu = args.integer("--cpu");
  if (args.failed()) return 2;
  if (!(rate > 0) || !(seconds > 0) || robots < 1 || (kind != "garbage" && kind != "forged"))
    return args.usage_error("--rate and --seconds > 0, --robots >= 1, --kind garbage|forged");
  if (cpu >= 0) amorph::pin_this_thread(static_cast<int>(cpu));
  lcm::LCM lcm(args.str("--url"));
  if (!lcm.good()) {
    std::fprintf(stderr, "lcm_flood: LCM did not start\n");
    return 1;
  }
  std::mt19937_64 rng(7);
  // A pool of prepared messages, so that sending costs only the publish.
  std::vector<std::vector<uint8_t>> pool(256);
  for (size_t i = 0; i < pool.size(); ++i) {
    if (kind == "garbage") {
      pool[i].resize(16 + rng() % 585);
      for (uint8_t& b : pool[i]) b = static_cast<uint8_t>(rng());
    } else {
      amorph_lcm::observation_t o{};
      o.n_limbs = 7;
      o.features_per_limb = 19;
      o.n_tokens = 7 * 19;
      o.robot_id = static_cast<int32_t>(i % static_cast<size_t>(robots));
      o.incarnation = static_cast<int64_t>(rng() | 1);
      o.sequence = static_cast<int64_t>(rng() >> 2);
      o.tokens.assign(7 * 19, 0.5f);
      for (uint8_t& b : o.mac) b = static_cast<uint8_t>(rng());
      pool[i].resize(static_cast<size_t>(o.getEncodedSize()));
      o.encode(pool[i].data(), 0, static_cast<int>(pool[i].size()));
    }
  }
  const int64_t start = amorph::monotonic_ns();
  const int64_t total = static_cast<int64_t>(rate * seconds);
  int64_t sent = 0, failed = 0;
  for (int64_t ms = 0; sent < total; ++ms) {
    const int64_t due = std::min(total, static_cast<int64_t>(rate * (ms + 1) / 1000.0));
    for (; sent < due; ++sent) {
      const auto& m = pool[static_cast<size_t>(sent) % pool.size()];
      failed += lcm.publish(channel, m.data(), static_cast<unsigned>(m.size())) != 0;
    }
    const int64_t next = start + (ms + 1) * 1'000'000;
    timespec ts{static_cast<time_t>(next / 1'000'000'000), static_cast<long>(next % 1'000'000'000)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
  const double wall = (amorph::monotonic_ns() - start) * 1e-9;
  std::printf("{\"sent\": %lld, \"failed\": %lld, \"wall_s\": %.3f, \"rate\": %.0f}\n",
              static_cast<long long>(sent), static_cast<long long>(failed), wall, sent / wall);
  return 0;
}
