// lcm_mac: what authenticated control costs per message: MessageKey::sign and verify (libsodium
// crypto_auth, HMAC-SHA-512-256) on encoded observation_t and action_t of several limb counts,
// median and p99 of --repeats timed calls after a warm-up, on one pinned thread.
//
//   lcm_mac [--repeats N] [--cpu C]
#include <algorithm>
#include <cstdio>
#include <vector>

#include "amorph/clock.h"
#include "amorph/node/messages.h"
#include "args.h"

namespace {

template <typename F>
std::pair<double, double> time_ns(F f, int repeats) {
  std::vector<double> ns;
  for (int i = 0; i < repeats / 10; ++i) f();  // warm-up
  for (int i = 0; i < repeats; ++i) {
    const int64_t t0 = amorph::monotonic_ns();
    f();
    ns.push_back(static_cast<double>(amorph::monotonic_ns() - t0));
  }
  std::sort(ns.begin(), ns.end());
  return {ns[ns.size() / 2], ns[ns.size() * 99 / 100]};
}

}  // namespace

int main(int argc, char** argv) {
  amorph::cli::ArgParser args("lcm_mac", "Cost of signing and verifying LCM messages.");
  args.option("--repeats", "N", "timed calls per case", "20000");
  args.option("--cpu", "C", "pin to CPU C (-1: do not pin)", "0");
  if (!args.parse(argc, argv)) return args.exit_code();
  const int repeats = static_cast<int>(args.integer("--repeats"));
  const long long cpu = args.integer("--cpu");
  if (args.failed()) return 2;
  if (repeats < 10) return args.usage_error("--repeats must be >= 10");
  if (cpu >= 0) amorph::pin_this_thread(static_cast<int>(cpu));
  uint8_t bytes[amorph::node::kKeyBytes] = {1, 2, 3};
  auto key = amorph::node::MessageKey::from_bytes(bytes).key;
  std::printf("%-24s %6s %10s %10s %10s %10s\n", "message", "bytes", "sign p50", "sign p99",
              "verify p50", "verify p99");
  for (int limbs : {3, 7, 9, 32}) {
    amorph_lcm::observation_t o{};
    o.n_limbs = limbs;
    o.features_per_limb = 19;
    o.n_tokens = limbs * 19;
    o.tokens.assign(static_cast<size_t>(o.n_tokens), 0.25f);
    amorph_lcm::action_t a{};
    a.n_limbs = limbs;
    a.actions.assign(static_cast<size_t>(limbs), 0.5f);
    for (int kind = 0; kind < 2; ++kind) {
      std::vector<uint8_t> buf(static_cast<size_t>(kind == 0 ? o.getEncodedSize()
                                                             : a.getEncodedSize()));
      const int n = kind == 0 ? amorph::node::encode_message(o, buf.data(), buf.size(), key.get())
                              : amorph::node::encode_message(a, buf.data(), buf.size(), key.get());
      volatile bool ok = true;
      const auto s = time_ns([&] { key->sign(buf.data(), static_cast<size_t>(n)); }, repeats);
      const auto v = time_ns([&] { ok = ok && key->verify(buf.data(), static_cast<size_t>(n)); },
                             repeats);
      if (!ok) return 1;
      char name[40];
      std::snprintf(name, sizeof name, "%s %d x 19", kind == 0 ? "observation" : "action", limbs);
      if (kind == 1) std::snprintf(name, sizeof name, "action %d limbs", limbs);
      std::printf("%-24s %6d %8.0f ns %8.0f ns %8.0f ns %8.0f ns\n", name, n, s.first, s.second,
                  v.first, v.second);
    }
  }
  return 0;
}
