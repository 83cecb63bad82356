// Parity with PyTorch through tools/torch_to_amorph.py: PyTorch's TransformerModel (the
// reference's module layout) with random weights is saved, converted by the real converter and
// run by the runtime; outputs must match PyTorch's for several shapes and limb counts. Also the
// converter's refusals. Needs /usr/bin/python3 with Debian's python3-torch (tools/setup.sh).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "amorph/session.h"
#include "support/run_command.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

const std::string kRoot = AMORPH_SOURCE_DIR;
const std::string kAmorph = AMORPH_BINARY;

using testing::CommandResult;
using testing::run_command;

std::vector<float> read_floats(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  std::vector<float> v(static_cast<size_t>(in.tellg()) / 4);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
  return v;
}

class TorchParity : public ::testing::TestWithParam<const char*> {};

TEST_P(TorchParity, RuntimeMatchesPyTorch) {
  const std::string dir = ::testing::TempDir() + "/torch_case_" + GetParam();
  CommandResult made = run_command("/usr/bin/python3 " + kRoot + "/tests/tools/torch_reference_case.py --case " +
                 GetParam() + " --out " + dir);
  ASSERT_EQ(made.status, 0) << made.output;
  int F = 0, O = 0;
  std::istringstream(made.output) >> F >> O;
  LoadResult r = Policy::load_file(dir + "/model.amorph");
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_EQ(r.policy->config().features_per_token, F);
  ASSERT_EQ(r.policy->config().outputs_per_token, O);
  auto s = Session::create(r.policy, 24);
  ASSERT_TRUE(s.ok());
  for (int n : {1, 3, 7, 13, 24}) {
    auto tokens = read_floats(dir + "/tokens_" + std::to_string(n) + ".f32");
    auto expected = read_floats(dir + "/expected_" + std::to_string(n) + ".f32");
    ASSERT_EQ(tokens.size(), static_cast<size_t>(n * F));
    ASSERT_EQ(expected.size(), static_cast<size_t>(n * O));
    std::vector<float> actions(n * O);
    ASSERT_EQ(s.session->act(tokens.data(), n, actions.data()), ActStatus::kOk);
    // float32 on both sides with different summation orders. The weights here are heavier than
    // trained ones (N(0, 1/fan_in), LN gains +-20%), so attention logits reach ~50 and rounding
    // differences grow: against a double-precision evaluation we measured PyTorch within 2e-6
    // and the reference kernels within 3.5e-5 (13 limbs). A wrong weight or op errs by > 1e-2.
    EXPECT_TRUE(testing::all_close(actions, expected, expected.size(), 1e-4, 1e-4))
        << GetParam() << " at " << n << " limbs";
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, TorchParity,
                         ::testing::Values("paper_actor", "paper_critic", "small_four_heads_plain",
                                           "pre_norm", "one_layer_wide_out"));

TEST(TorchConverter, RefusesWhatItCannotConvert) {
  const std::string dir = ::testing::TempDir() + "/torch_refusals";
  CommandResult made = run_command("/usr/bin/python3 " + kRoot +
                 "/tests/tools/torch_reference_case.py --case small_four_heads_plain --out " + dir);
  ASSERT_EQ(made.status, 0) << made.output;
  const std::string conv = "/usr/bin/python3 " + kRoot + "/tools/torch_to_amorph.py";
  CommandResult heads = run_command(conv + " --state-dict " + dir + "/model.pt --heads 5 --out " + dir + "/x.amorph");
  EXPECT_EQ(heads.status, 1);
  EXPECT_NE(heads.output.find("--heads 5 does not divide d_model 32"), std::string::npos)
      << heads.output;
  CommandResult missing = run_command(conv + " --state-dict /nonexistent.pt --heads 2 --out " + dir + "/x.amorph");
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("cannot load"), std::string::npos) << missing.output;
  // A state_dict with a tensor removed.
  CommandResult broken = run_command("/usr/bin/python3 -c \"import torch; s = torch.load('" + dir +
                   "/model.pt'); del s['transformer_encoder.layers.1.linear2.weight']; "
                   "torch.save(s, '" + dir + "/broken.pt')\"");
  ASSERT_EQ(broken.status, 0) << broken.output;
  CommandResult conv_broken = run_command(conv + " --state-dict " + dir + "/broken.pt --heads 4 --out " + dir + "/x.amorph");
  EXPECT_EQ(conv_broken.status, 1);
  EXPECT_NE(conv_broken.output.find("transformer_encoder.layers.1.linear2.weight"),
            std::string::npos)
      << conv_broken.output;
  // A whole-policy checkpoint with two candidate models needs --prefix.
  CommandResult two = run_command("/usr/bin/python3 -c \"import torch; s = torch.load('" + dir +
                "/model.pt'); t = {'critic1.' + k: v for k, v in s.items()}; "
                "t.update({'critic2.' + k: v for k, v in s.items()}); torch.save(t, '" + dir +
                "/twin.pt')\"");
  ASSERT_EQ(two.status, 0) << two.output;
  CommandResult ambiguous = run_command(conv + " --state-dict " + dir + "/twin.pt --heads 4 --critic --out " + dir + "/x.amorph");
  EXPECT_EQ(ambiguous.status, 1);
  EXPECT_NE(ambiguous.output.find("--prefix"), std::string::npos) << ambiguous.output;
  CommandResult chosen = run_command(conv + " --state-dict " + dir + "/twin.pt --heads 4 --critic --prefix critic2. --out " +
                   dir + "/twin2.amorph");
  EXPECT_EQ(chosen.status, 0) << chosen.output;
  LoadResult r = Policy::load_file(dir + "/twin2.amorph");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.policy->config().output_squash, OutputSquash::kIdentity);
  EXPECT_EQ(r.policy->metadata().role, "critic");
}

// --verify runs the model in PyTorch and the result in `amorph act`. A saved module (here the
// reference's Actor, 4 heads) knows its head count: a wrong --heads fails and writes nothing. A
// bare state_dict is checked against the reference module built with --heads.
TEST(TorchConverter, VerifyCatchesAWrongHeadCount) {
  const std::string dir = ::testing::TempDir() + "/torch_verify";
  CommandResult made = run_command(
      "mkdir -p " + dir + " && /usr/bin/python3 -c \"import sys, torch; sys.path.insert(0, '" +
      kRoot + "/tools/python'); import amorpheus_torch; torch.manual_seed(3); "
      "m = amorpheus_torch.Actor(19, d_model=32, heads=4, ff_dim=64, layers=2); "
      "torch.save(m, '" + dir + "/actor.pt'); torch.save(m.actor.state_dict(), '" + dir +
      "/state.pt')\"");
  ASSERT_EQ(made.status, 0) << made.output;
  const std::string conv = "/usr/bin/python3 " + kRoot + "/tools/torch_to_amorph.py --verify "
                           "--amorph " + kAmorph + " --state-dict " + dir;
  CommandResult right = run_command(conv + "/actor.pt --heads 4 --out " + dir + "/right.amorph");
  ASSERT_EQ(right.status, 0) << right.output;
  EXPECT_NE(right.output.find("verified: amorph and PyTorch agree"), std::string::npos)
      << right.output;
  EXPECT_TRUE(Policy::load_file(dir + "/right.amorph").ok());
  CommandResult wrong = run_command(conv + "/actor.pt --heads 2 --out " + dir + "/wrong.amorph");
  EXPECT_EQ(wrong.status, 1) << wrong.output;
  EXPECT_NE(wrong.output.find("--verify: amorph and PyTorch differ by"), std::string::npos)
      << wrong.output;
  EXPECT_FALSE(std::ifstream(dir + "/wrong.amorph").good()) << "a failed check left a file";
  EXPECT_FALSE(std::ifstream(dir + "/wrong.amorph.tmp").good());
  CommandResult bare = run_command(conv + "/state.pt --heads 4 --out " + dir + "/bare.amorph");
  EXPECT_EQ(bare.status, 0) << bare.output;
  EXPECT_NE(bare.output.find("verified"), std::string::npos) << bare.output;
}

}  // namespace
}  // namespace amorph
