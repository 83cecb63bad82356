// lcm_fuzz_seeds DIR: writes the seeds of lcm_messages_fuzz (tests/fuzz/seeds/lcm_messages/):
// one well-formed message of each type, unsigned (kinds 0..2) and signed with the fuzzer's key
// (kinds 3..5). Rerun it after a change to schemas/*.lcm: the old seeds would then all be
// refused at the type hash, and the fuzzer would start far from anything that decodes.
#include <cstdio>
#include <fstream>
#include <string>

#include "lcm/wire.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: lcm_fuzz_seeds DIR\n");
    return 2;
  }
  using namespace amorph;
  namespace testing = amorph::testing;
  // The same bytes as kFuzzKey in tests/fuzz/lcm_messages_fuzz.cpp.
  const uint8_t key_bytes[amorph::node::kKeyBytes] = {'a', 'm', 'o', 'r', 'p', 'h', '-',
                                              'f', 'u', 'z', 'z'};
  const auto key = amorph::node::MessageKey::from_bytes(key_bytes).key;
  const auto body = testing::chain_announcement(3, 4, 19, 99);
  const auto observation =
      testing::observation_of(body, 12, testing::random_tokens(4, 19, 1));
  amorph_lcm::action_t action{};
  action.n_limbs = 4;
  action.robot_id = 3;
  action.incarnation = 99;
  action.sequence = 12;
  action.node_id = 5;
  action.batch_robots = 1;
  action.actions = {0.1f, -0.2f, 0.3f, -0.4f};
  auto write = [&](const std::string& name, uint8_t kind, const std::vector<uint8_t>& bytes) {
    std::ofstream out(std::string(argv[1]) + "/" + name, std::ios::binary);
    out.put(static_cast<char>(kind));
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return static_cast<bool>(out);
  };
  bool ok = write("observation", 0, testing::encode_message(observation)) &&
            write("action", 1, testing::encode_message(action)) &&
            write("morphology", 2, testing::encode_message(body)) &&
            write("observation_signed", 3, testing::encode_message(observation, key.get())) &&
            write("action_signed", 4, testing::encode_message(action, key.get())) &&
            write("morphology_signed", 5, testing::encode_message(body, key.get()));
  if (!ok) std::fprintf(stderr, "lcm_fuzz_seeds: cannot write into %s\n", argv[1]);
  return ok ? 0 : 1;
}
