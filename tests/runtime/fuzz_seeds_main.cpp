// Writes the policy-file fuzzer's seeds (tests/fuzz/seeds/policy_file): one small file per
// architecture and variant, each prefixed by the fuzzer's mode byte (0: the file as it is, 1:
// its CRC stamped again after mutation). Usage: runtime_policy_fuzz_seeds DIR
#include <cstdio>
#include <fstream>
#include <string>

#include "support/random_policy.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  using namespace amorph;
  NetworkConfig transformer = testing::paper_actor_config();
  TransformerConfig& t = transformer.transformer();
  t.d_model = 8;
  t.heads = 2;
  t.ff_dim = 8;
  t.layers = 1;
  struct Seed {
    const char* name;
    NetworkConfig config;
  };
  const Seed seeds[] = {
      {"transformer_actor", transformer},
      {"smp_both_ways_actor", testing::small_smp_config(SmpMessages::kBothWays, false)},
      {"smp_bottom_up_critic", testing::small_smp_config(SmpMessages::kBottomUp, true)},
      {"smp_top_down_star", testing::small_smp_config(SmpMessages::kTopDown, false,
                                                      GraphKind::kStar)},
      {"smp_none_critic", testing::small_smp_config(SmpMessages::kNone, true)},
      {"nervenet_morphology", testing::small_nervenet_config(GraphKind::kMorphology)},
      {"nervenet_full_critic", testing::small_nervenet_config(GraphKind::kFull, true)},
  };
  for (const Seed& seed : seeds) {
    NetworkConfig c = seed.config;
    if (SmpConfig* s = c.as<SmpConfig>()) {  // keep the seeds small
      s->msg_dim = 2;
      s->up_hidden = 3;
      s->mlp_hidden1 = 4;
      s->mlp_hidden2 = 3;
    }
    if (NerveNetConfig* n = c.as<NerveNetConfig>()) {
      n->hidden_dim = 3;
      n->mlp_hidden = {2};
    }
    const std::vector<uint8_t> bytes = testing::random_policy_bytes(c, 1);
    for (const char mode : {'\0', '\1'}) {
      const std::string path = std::string(argv[1]) + "/" + seed.name + "_" + char('0' + mode);
      std::ofstream out(path, std::ios::binary);
      out.put(mode);
      out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
      if (!out) {
        std::fprintf(stderr, "cannot write %s\n", path.c_str());
        return 1;
      }
    }
  }
  return 0;
}
