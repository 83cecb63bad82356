// Parity with PyTorch through tools/torch_to_amorph.py: PyTorch's TransformerModel (the
// reference's module layout) with random weights is saved, converted by the real converter and
// run by the runtime; outputs must match PyTorch's for several shapes and limb counts. The same
// for SMP (tools/python/smp_torch.py, the reference's ModularActor / ModularCritic layout): every
// message variant, actor and critic, on several robots' graphs and the policy's graph kinds. And
// for NerveNet (tools/python/nervenet_torch.py): every graph kind, actor and critic, several
// sizes, on a walker, its flipped twin, a humanoid-like tree, a star and one limb. Also the
// converter's refusals. Needs /usr/bin/python3 with Debian's python3-torch (tools/setup.sh).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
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
  EXPECT_EQ(r.policy->format_major(), 2);  // the converter writes the current format
  EXPECT_EQ(r.policy->format_minor(), 0);
  ASSERT_NE(r.policy->config().as<TransformerConfig>(), nullptr);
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

// SMP. Each case (tests/tools/smp_reference_case.py) is a module of smp_torch.py with random
// weights, saved as a state_dict in the reference's layout and converted by the converter's
// command line; its robots are given to act() by their own trees (the runtime makes the
// policy's graph kind from them, as PyTorch was given it).
struct SmpRobot {
  std::string name;
  int limbs = 0;
  std::vector<int> parents;
};

std::vector<SmpRobot> read_robots(const std::string& path) {
  std::vector<SmpRobot> robots;
  std::ifstream in(path);
  std::string name, list;
  int limbs = 0;
  while (in >> name >> limbs >> list) {
    SmpRobot r{name, limbs, {}};
    std::istringstream items(list);
    for (std::string item; std::getline(items, item, ',');) r.parents.push_back(std::stoi(item));
    robots.push_back(r);
  }
  return robots;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(a[i]) - b[i]));
  return worst;
}

class SmpTorchParity : public ::testing::TestWithParam<const char*> {};

TEST_P(SmpTorchParity, RuntimeMatchesPyTorch) {
  const std::string dir = ::testing::TempDir() + "/smp_case_" + GetParam();
  CommandResult made = run_command("/usr/bin/python3 " + kRoot +
                                   "/tests/tools/smp_reference_case.py --case " + GetParam() +
                                   " --out " + dir);
  ASSERT_EQ(made.status, 0) << made.output;
  int F = 0, O = 0, messages = 0, graph = 0, M = 0, C = 0, U = 0, H1 = 0, H2 = 0, A = 0;
  float scale = 0;
  std::istringstream(made.output) >> F >> O >> messages >> graph >> M >> C >> U >> H1 >> H2 >>
      A >> scale;
  LoadResult r = Policy::load_file(dir + "/model.amorph");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.policy->format_major(), 2);
  const NetworkConfig& config = r.policy->config();
  const SmpConfig* smp = config.as<SmpConfig>();
  ASSERT_NE(smp, nullptr) << "not an SMP file";
  EXPECT_EQ(config.features_per_token, F);
  ASSERT_EQ(config.outputs_per_token, O);
  EXPECT_EQ(config.output_squash, A ? OutputSquash::kIdentity : OutputSquash::kTanh);
  EXPECT_FLOAT_EQ(config.output_scale, scale);
  EXPECT_EQ(static_cast<int>(smp->messages), messages);
  EXPECT_EQ(static_cast<int>(smp->graph), graph);
  EXPECT_EQ(smp->msg_dim, M);
  EXPECT_EQ(smp->max_children, C);
  EXPECT_EQ(smp->up_hidden, U);
  EXPECT_EQ(smp->mlp_hidden1, H1);
  EXPECT_EQ(smp->mlp_hidden2, H2);
  EXPECT_EQ(smp->action_features, A);
  EXPECT_EQ(r.policy->metadata().role, A ? "critic" : "actor");

  const std::vector<SmpRobot> robots = read_robots(dir + "/robots.txt");
  ASSERT_GE(robots.size(), 5u) << "the case lost its robots";
  int max_limbs = 0;
  for (const SmpRobot& robot : robots) max_limbs = std::max(max_limbs, robot.limbs);
  auto s = Session::create(r.policy, max_limbs, static_cast<int>(robots.size()));
  ASSERT_TRUE(s.ok()) << s.message;
  std::vector<float> all_tokens, all_outputs;
  std::vector<int> all_parents, all_limbs;
  double worst = 0;
  for (const SmpRobot& robot : robots) {
    auto tokens = read_floats(dir + "/tokens_" + robot.name + ".f32");
    auto expected = read_floats(dir + "/expected_" + robot.name + ".f32");
    ASSERT_EQ(tokens.size(), static_cast<size_t>(robot.limbs * F)) << robot.name;
    ASSERT_EQ(expected.size(), static_cast<size_t>(robot.limbs * O)) << robot.name;
    std::vector<float> out(expected.size());
    ASSERT_EQ(s.session->act(tokens.data(), robot.parents.data(), robot.limbs, out.data()),
              ActStatus::kOk)
        << robot.name;
    // float32 on both sides, summed in different orders, through MLPs up to 400-300 wide and
    // messages normalised at every limb; the weights are heavier than trained ones (N(0,
    // 1/fan_in)). Measured: at most 3.6e-7 absolute over every case and robot (the printout
    // below), 28 times under the tolerance; a wrong message slot, graph or weight errs by more
    // than 1e-3 (smp_reference_case.py checks that its cases tell the flip and the graph kind
    // apart by that much).
    EXPECT_TRUE(testing::all_close(out, expected, expected.size(), 1e-5, 1e-5))
        << GetParam() << " on the " << robot.name;
    worst = std::max(worst, max_abs_diff(out, expected));
    // Star and line graphs are made from the limb count: a call without parents is the same
    // (but for the flipped mark, which only parents carry). The morphology graph needs them.
    std::vector<float> no_graph(expected.size());
    const ActStatus without = s.session->act(tokens.data(), robot.limbs, no_graph.data());
    if (smp->graph == GraphKind::kMorphology) {
      EXPECT_EQ(without, ActStatus::kMissingGraph) << robot.name;
    } else if (robot.parents[0] == kNoParent) {
      ASSERT_EQ(without, ActStatus::kOk) << robot.name;
      EXPECT_EQ(no_graph, out) << robot.name << " without parents";
    }
    all_tokens.insert(all_tokens.end(), tokens.begin(), tokens.end());
    all_parents.insert(all_parents.end(), robot.parents.begin(), robot.parents.end());
    all_limbs.push_back(robot.limbs);
    all_outputs.insert(all_outputs.end(), out.begin(), out.end());
  }
  std::printf("[ smp parity ] %s: max |amorph - PyTorch| %.3g over %zu robots\n", GetParam(),
              worst, robots.size());
  // Every robot in one act_batch (different graphs, depths, flipped and plain roots mixed):
  // each robot's outputs must be the ones its own act() gave, in either order.
  std::vector<float> batched(all_outputs.size());
  ASSERT_EQ(s.session->act_batch(all_tokens.data(), all_parents.data(), all_limbs.data(),
                                 static_cast<int>(robots.size()), batched.data()),
            ActStatus::kOk);
  EXPECT_EQ(batched, all_outputs) << "act_batch differs from act() by up to "
                                  << max_abs_diff(batched, all_outputs);
  // Reversed: the robot order changes which rows share a level.
  std::vector<float> rev_tokens, rev_outputs;
  std::vector<int> rev_parents, rev_limbs;
  {
    size_t t_at = all_tokens.size(), o_at = all_outputs.size(), p_at = all_parents.size();
    for (size_t i = robots.size(); i-- > 0;) {
      const size_t n = static_cast<size_t>(robots[i].limbs);
      t_at -= n * F;
      o_at -= n * O;
      p_at -= n;
      rev_tokens.insert(rev_tokens.end(), all_tokens.begin() + t_at,
                        all_tokens.begin() + t_at + n * F);
      rev_outputs.insert(rev_outputs.end(), all_outputs.begin() + o_at,
                         all_outputs.begin() + o_at + n * O);
      rev_parents.insert(rev_parents.end(), all_parents.begin() + p_at,
                         all_parents.begin() + p_at + n);
      rev_limbs.push_back(robots[i].limbs);
    }
  }
  ASSERT_EQ(s.session->act_batch(rev_tokens.data(), rev_parents.data(), rev_limbs.data(),
                                 static_cast<int>(robots.size()), batched.data()),
            ActStatus::kOk);
  EXPECT_EQ(batched, rev_outputs) << "act_batch (reversed) differs from act() by up to "
                                  << max_abs_diff(batched, rev_outputs);
}

INSTANTIATE_TEST_SUITE_P(Cases, SmpTorchParity,
                         ::testing::Values("actor_both_ways", "actor_bottom_up", "actor_top_down",
                                           "actor_none", "critic_both_ways", "critic_bottom_up",
                                           "critic_top_down", "critic_none",
                                           "actor_both_ways_star", "critic_both_ways_line",
                                           "actor_top_down_line",
                                           "actor_both_ways_three_outputs"));

TEST(TorchConverter, RefusesWhatItCannotConvertSmp) {
  const std::string dir = ::testing::TempDir() + "/smp_refusals";
  CommandResult made = run_command("/usr/bin/python3 " + kRoot +
                                   "/tests/tools/smp_reference_case.py --case actor_bottom_up "
                                   "--out " + dir);
  ASSERT_EQ(made.status, 0) << made.output;
  const std::string conv = "/usr/bin/python3 " + kRoot + "/tools/torch_to_amorph.py --arch smp";
  const std::string model = dir + "/model.pt", out = " --out " + dir + "/x.amorph";
  auto refused = [&](const std::string& args, const std::string& says, int status = 1) {
    CommandResult c = run_command(conv + " " + args + out);
    EXPECT_EQ(c.status, status) << args << "\n" << c.output;
    EXPECT_NE(c.output.find(says), std::string::npos) << args << "\n" << c.output;
  };
  // --heads (and --pre-norm) are the transformer's: a usage error.
  refused("--state-dict " + model + " --heads 2", "--heads is a transformer setting", 2);
  refused("--state-dict " + model + " --pre-norm", "--pre-norm is a transformer setting", 2);
  refused("--state-dict " + model + " --graph full", "invalid choice: 'full'", 2);
  // Broken state_dicts, each one edit of the case's.
  CommandResult edits = run_command(
      "/usr/bin/python3 -c \"import torch\n"
      "def edit(name, change):\n"
      "    s = torch.load('" + model + "')\n"
      "    change(s)\n"
      "    torch.save(s, '" + dir + "/' + name + '.pt')\n"
      "edit('missing', lambda s: s.pop('sNet.0.fc2.weight'))\n"
      "edit('l2', lambda s: s.update({'sNet.0.action_base.l2.weight': torch.zeros(48, 65)}))\n"
      "edit('fc2', lambda s: s.update({'sNet.0.fc2.weight': s['sNet.0.fc2.weight'][:, :-1]}))\n"
      "edit('head', lambda s: s.update({'sNet.0.action_base.l1.weight': torch.zeros(64, 50)}))\n"
      "edit('alias', lambda s: s.update({k.replace('sNet.0.', 'sNet000.'): v + (k == "
      "'sNet.0.fc3.bias') for k, v in list(s.items())}))\n"
      "edit('extra', lambda s: s.update({'actor.0.base.l1.weight': torch.zeros(1)}))\"");
  ASSERT_EQ(edits.status, 0) << edits.output;
  // A missing tensor, named as the file names it.
  refused("--state-dict " + dir + "/missing.pt", "state_dict has no 'sNet.0.fc2.weight'");
  // Shapes that do not fit together.
  refused("--state-dict " + dir + "/l2.pt",
          "sNet.0.action_base.l2.weight has 65 inputs, expected 64");
  refused("--state-dict " + dir + "/fc2.pt",
          "sNet.0.fc2.weight has 63 inputs: expected fc1's 32 outputs plus msg_dim 8 times "
          "max_children");
  refused("--state-dict " + dir + "/head.pt",
          "sNet.0.action_base.l1.weight has 50 inputs, expected 51 (features + msg_dim * "
          "max_children)");
  // The reference's copies of the shared module must be copies.
  refused("--state-dict " + dir + "/alias.pt",
          "state_dict key 'sNet000.fc3.bias' differs from 'sNet.0.fc3.bias'");
  refused("--state-dict " + dir + "/extra.pt",
          "state_dict key 'actor.0.base.l1.weight' is not part of an SMP actor that passes "
          "bottom-up messages only");
  // The role is in the modules: an actor is not converted as a critic.
  refused("--state-dict " + model + " --critic", "holds an SMP actor");
  // A top-down-only network's shapes do not fix msg_dim.
  const std::string td = ::testing::TempDir() + "/smp_refusals_td";
  ASSERT_EQ(run_command("/usr/bin/python3 " + kRoot +
                        "/tests/tools/smp_reference_case.py --case critic_top_down --out " + td)
                .status, 0);
  refused("--critic --state-dict " + td + "/model.pt", "give --msg-dim");
  refused("--critic --state-dict " + td + "/model.pt --msg-dim 12",
          "msg_base.l3.weight has 32 outputs: not msg_dim times max_children for --msg-dim 12");
  CommandResult by_slots = run_command(conv + " --critic --max-children 4 --state-dict " + td +
                                       "/model.pt" + out);
  EXPECT_EQ(by_slots.status, 0) << by_slots.output;

  // A whole-TD3 checkpoint: two SMP networks need --prefix; with it, either converts.
  ASSERT_EQ(run_command("/usr/bin/python3 -c \"import torch; a = torch.load('" + model +
                        "'); c = torch.load('" + td + "/model.pt'); t = {'actor.' + k: v for "
                        "k, v in a.items()}; t.update({'critic.' + k: v for k, v in c.items()}); "
                        "torch.save(t, '" + dir + "/td3.pt')\"")
                .status, 0);
  refused("--state-dict " + dir + "/td3.pt", "pick one with --prefix");
  CommandResult critic = run_command(conv + " --state-dict " + dir + "/td3.pt --prefix critic. "
                                     "--critic --msg-dim 8 --out " + dir + "/critic.amorph");
  ASSERT_EQ(critic.status, 0) << critic.output;
  LoadResult r = Policy::load_file(dir + "/critic.amorph");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.policy->config().output_squash, OutputSquash::kIdentity);
  EXPECT_EQ(r.policy->config().outputs_per_token, 2);
  ASSERT_NE(r.policy->config().as<SmpConfig>(), nullptr);
  EXPECT_EQ(r.policy->config().as<SmpConfig>()->messages, SmpMessages::kTopDown);
  EXPECT_EQ(r.policy->metadata().role, "critic");
  CommandResult actor = run_command(conv + " --state-dict " + dir + "/td3.pt --prefix actor. "
                                    "--verify --amorph " + kAmorph + " --out " + dir +
                                    "/actor.amorph");
  ASSERT_EQ(actor.status, 0) << actor.output;
  EXPECT_NE(actor.output.find("verified"), std::string::npos) << actor.output;
  // ... and the transformer's options stay the transformer's.
  CommandResult graph = run_command("/usr/bin/python3 " + kRoot + "/tools/torch_to_amorph.py "
                                    "--state-dict " + model + " --heads 2 --graph star" + out);
  EXPECT_EQ(graph.status, 2) << graph.output;
  EXPECT_NE(graph.output.find("--graph is an SMP setting"), std::string::npos) << graph.output;
}

// --verify for SMP runs PyTorch and `amorph act --parents` on several robots. A saved module
// knows its own max_action: a wrong --max-action fails and writes nothing.
TEST(TorchConverter, VerifySmp) {
  const std::string dir = ::testing::TempDir() + "/smp_verify";
  CommandResult made = run_command(
      "mkdir -p " + dir + " && /usr/bin/python3 -c \"import sys, torch; sys.path.insert(0, '" +
      kRoot + "/tools/python'); import smp_torch; torch.manual_seed(3); "
      "m = smp_torch.SmpActor(19, msg_dim=16, max_children=3, max_action=0.5, up_hidden=32, "
      "hidden1=64, hidden2=48); torch.save(m, '" + dir + "/actor.pt'); "
      "torch.save(m.state_dict(), '" + dir + "/state.pt')\"");
  ASSERT_EQ(made.status, 0) << made.output;
  const std::string conv = "/usr/bin/python3 " + kRoot + "/tools/torch_to_amorph.py --arch smp "
                           "--verify --amorph " + kAmorph + " --state-dict " + dir;
  CommandResult right =
      run_command(conv + "/actor.pt --max-action 0.5 --out " + dir + "/right.amorph");
  ASSERT_EQ(right.status, 0) << right.output;
  EXPECT_NE(right.output.find("verified: amorph and PyTorch agree"), std::string::npos)
      << right.output;
  EXPECT_NE(right.output.find("walker, flipped walker, star, line"), std::string::npos)
      << right.output;
  EXPECT_TRUE(Policy::load_file(dir + "/right.amorph").ok());
  CommandResult wrong =
      run_command(conv + "/actor.pt --max-action 1 --out " + dir + "/wrong.amorph");
  EXPECT_EQ(wrong.status, 1) << wrong.output;
  EXPECT_NE(wrong.output.find("--verify: amorph and PyTorch differ by"), std::string::npos)
      << wrong.output;
  EXPECT_FALSE(std::ifstream(dir + "/wrong.amorph").good()) << "a failed check left a file";
  EXPECT_FALSE(std::ifstream(dir + "/wrong.amorph.tmp").good());
  CommandResult bare = run_command(conv + "/state.pt --graph line --out " + dir + "/bare.amorph");
  EXPECT_EQ(bare.status, 0) << bare.output;
  EXPECT_NE(bare.output.find("verified"), std::string::npos) << bare.output;
}

// NerveNet. tests/tools/nervenet_reference_case.py writes every case in one Python process (torch
// loads once): a NerveNet of nervenet_torch.py with random weights, saved as a state_dict and
// converted by the converter's command line (its main()), and PyTorch's outputs on each robot,
// given to act() by the robot's own tree (the runtime makes the policy's graph kind from it).
struct NerveNetCase {
  int F = 0, O = 0, graph = 0, H = 0, T = 0, critic = 0, status = -1;
  float scale = 0;
  std::vector<int> mlp_hidden;
};

const std::string kNerveNetDir = ::testing::TempDir() + "/nervenet_cases";

// Every case, from one run of the script (made on first use); "" when it ran, else its output.
const std::map<std::string, NerveNetCase>& nervenet_cases(std::string* failure) {
  static std::string failed;
  static const std::map<std::string, NerveNetCase> cases = [] {
    std::map<std::string, NerveNetCase> out;
    const CommandResult made = run_command("/usr/bin/python3 " + kRoot +
                                           "/tests/tools/nervenet_reference_case.py --cases " +
                                           kNerveNetDir);
    if (made.status != 0) {
      failed = made.output.empty() ? "no output" : made.output;
      return out;
    }
    std::istringstream lines(made.output);
    for (std::string line; std::getline(lines, line);) {
      std::istringstream in(line);
      std::string name;
      NerveNetCase c;
      int widths = 0;
      if (!(in >> name >> c.F >> c.O >> c.graph >> c.H >> c.T >> c.critic >> c.scale >> widths))
        continue;
      c.mlp_hidden.resize(static_cast<size_t>(widths));
      for (int& w : c.mlp_hidden) in >> w;
      out[name] = c;
    }
    return out;
  }();
  *failure = failed;
  return cases;
}

class NerveNetTorchParity : public ::testing::TestWithParam<const char*> {};

TEST_P(NerveNetTorchParity, RuntimeMatchesPyTorch) {
  std::string failure;
  const auto& cases = nervenet_cases(&failure);
  ASSERT_EQ(failure, "") << "nervenet_reference_case.py --cases failed";
  ASSERT_EQ(cases.count(GetParam()), 1u) << GetParam() << " is not one of the script's cases";
  const NerveNetCase& want = cases.at(GetParam());
  const std::string dir = kNerveNetDir + "/" + GetParam();
  LoadResult r = Policy::load_file(dir + "/model.amorph");
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.policy->format_major(), 2);
  EXPECT_EQ(r.policy->format_minor(), 0);
  const NetworkConfig& config = r.policy->config();
  const NerveNetConfig* nn = config.as<NerveNetConfig>();
  ASSERT_NE(nn, nullptr) << "not a NerveNet file";
  const int F = want.F, O = want.O;
  EXPECT_EQ(config.features_per_token, F);
  ASSERT_EQ(config.outputs_per_token, O);
  EXPECT_EQ(config.output_squash, want.critic ? OutputSquash::kIdentity : OutputSquash::kTanh);
  EXPECT_FLOAT_EQ(config.output_scale, want.scale);
  EXPECT_EQ(static_cast<int>(nn->graph), want.graph);
  EXPECT_EQ(nn->hidden_dim, want.H);
  EXPECT_EQ(nn->propagation_steps, want.T);
  EXPECT_EQ(nn->mlp_hidden, want.mlp_hidden);
  EXPECT_EQ(r.policy->metadata().role, want.critic ? "critic" : "actor");

  const std::vector<SmpRobot> robots = read_robots(dir + "/robots.txt");
  ASSERT_EQ(robots.size(), 5u) << "the case lost its robots";
  int max_limbs = 0;
  for (const SmpRobot& robot : robots) max_limbs = std::max(max_limbs, robot.limbs);
  auto s = Session::create(r.policy, max_limbs, static_cast<int>(robots.size()));
  ASSERT_TRUE(s.ok()) << s.message;
  std::vector<float> all_tokens, all_outputs;
  std::vector<int> all_parents, all_limbs;
  double worst = 0, share = 0;  // the largest error, and the largest share of the tolerance
  for (const SmpRobot& robot : robots) {
    auto tokens = read_floats(dir + "/tokens_" + robot.name + ".f32");
    auto expected = read_floats(dir + "/expected_" + robot.name + ".f32");
    ASSERT_EQ(tokens.size(), static_cast<size_t>(robot.limbs * F)) << robot.name;
    ASSERT_EQ(expected.size(), static_cast<size_t>(robot.limbs * O)) << robot.name;
    std::vector<float> out(expected.size());
    ASSERT_EQ(s.session->act(tokens.data(), robot.parents.data(), robot.limbs, out.data()),
              ActStatus::kOk)
        << robot.name;
    // float32 on both sides, summed in different orders (PyTorch averages with a matrix
    // product), through up to 5 propagation steps of a GRU; the weights are heavier than
    // trained ones (N(0, 1/fan_in)). Measured: at most 3.0e-7 absolute over every case and
    // robot (the printout below; 5.4e-7 with seeds 1-3), at most 3.5% of the tolerance; a
    // wrong graph errs by more than 1e-3 (nervenet_reference_case.py checks that its cases
    // tell the graph kinds apart by that much).
    EXPECT_TRUE(testing::all_close(out, expected, expected.size(), 1e-5, 1e-5))
        << GetParam() << " on the " << robot.name;
    for (size_t i = 0; i < out.size(); ++i) {
      const double d = std::abs(static_cast<double>(out[i]) - expected[i]);
      worst = std::max(worst, d);
      share = std::max(share, d / (1e-5 + 1e-5 * std::abs(static_cast<double>(expected[i]))));
    }
    // NerveNet ignores the flipped mark: the plain root gives the same outputs.
    if (robot.parents[0] == kFlippedRoot) {
      std::vector<int> plain = robot.parents;
      plain[0] = kNoParent;
      std::vector<float> unflipped(expected.size());
      ASSERT_EQ(s.session->act(tokens.data(), plain.data(), robot.limbs, unflipped.data()),
                ActStatus::kOk);
      EXPECT_EQ(unflipped, out) << robot.name << " with a plain root";
    }
    // Star, line and full graphs are made from the limb count: a call without parents is the
    // same. The morphology graph needs them.
    std::vector<float> no_graph(expected.size());
    const ActStatus without = s.session->act(tokens.data(), robot.limbs, no_graph.data());
    if (nn->graph == GraphKind::kMorphology) {
      EXPECT_EQ(without, ActStatus::kMissingGraph) << robot.name;
    } else {
      ASSERT_EQ(without, ActStatus::kOk) << robot.name;
      EXPECT_EQ(no_graph, out) << robot.name << " without parents";
    }
    all_tokens.insert(all_tokens.end(), tokens.begin(), tokens.end());
    all_parents.insert(all_parents.end(), robot.parents.begin(), robot.parents.end());
    all_limbs.push_back(robot.limbs);
    all_outputs.insert(all_outputs.end(), out.begin(), out.end());
  }
  std::printf("[ nervenet parity ] %s: max |amorph - PyTorch| %.3g (%.1f%% of the tolerance) "
              "over %zu robots\n", GetParam(), worst, 100 * share, robots.size());
  // Every robot in one act_batch: each robot's outputs must be the ones its own act() gave.
  std::vector<float> batched(all_outputs.size());
  ASSERT_EQ(s.session->act_batch(all_tokens.data(), all_parents.data(), all_limbs.data(),
                                 static_cast<int>(robots.size()), batched.data()),
            ActStatus::kOk);
  EXPECT_EQ(batched, all_outputs) << "act_batch differs from act() by up to "
                                  << max_abs_diff(batched, all_outputs);
}

INSTANTIATE_TEST_SUITE_P(Cases, NerveNetTorchParity,
                         ::testing::Values("actor_morphology", "actor_star", "actor_line",
                                           "actor_full_two_outputs", "actor_no_propagation",
                                           "critic_morphology", "critic_star_no_hidden",
                                           "critic_line_two_outputs", "critic_full"));

// The converter's NerveNet refusals and --verify, each one call of its main() in one Python
// process (nervenet_reference_case.py --cli): usage errors exit 2, what it cannot convert 1.
TEST(TorchConverter, NerveNetRefusalsAndVerify) {
  const std::string dir = ::testing::TempDir() + "/nervenet_cli";
  const CommandResult made = run_command("/usr/bin/python3 " + kRoot +
                                         "/tests/tools/nervenet_reference_case.py --cli " + dir +
                                         " --amorph " + kAmorph);
  ASSERT_EQ(made.status, 0) << made.output;
  std::map<std::string, std::pair<int, std::string>> said;
  {
    std::istringstream lines(made.output);
    for (std::string line; std::getline(lines, line);) {
      std::istringstream in(line);
      std::string name;
      int status = -1;
      if (in >> name >> status) said[name] = {status, line};
    }
  }
  auto expect = [&](const std::string& name, int status, const std::string& text) {
    ASSERT_EQ(said.count(name), 1u) << name << " did not run:\n" << made.output;
    EXPECT_EQ(said[name].first, status) << said[name].second;
    EXPECT_NE(said[name].second.find(text), std::string::npos) << said[name].second;
  };
  // Usage errors: the steps cannot be read from the shapes; other architectures' settings.
  expect("no_steps", 2, "required for --arch nervenet: --propagation-steps");
  expect("heads", 2, "--heads is a transformer setting: --arch nervenet");
  expect("msg_dim", 2, "--msg-dim is an SMP setting: --arch nervenet has no message slots");
  expect("smp_full", 2, "invalid choice: 'full'");  // the full graph stays NerveNet's
  expect("smp_steps", 2, "--propagation-steps is a NerveNet setting");
  expect("steps_range", 1, "--propagation-steps 17: must be in 0..16");
  expect("not_nervenet", 1, "no SMP network in the state_dict");
  // Broken state_dicts, each one edit of a good one, named as the file names them.
  expect("missing", 1, "state_dict has no 'gru.bias_hh'");
  expect("gru_shape", 1, "gru.weight_hh has shape (72, 23), expected (72, 24)");
  expect("message_end", 1, "message.2.weight has 20 outputs, expected 24 (hidden_dim");
  expect("output_widths", 1, "output.0.weight has 30 outputs, expected 32 (message.0's outputs");
  expect("depths", 1, "the message MLP has 3 layers and the output MLP 2");
  expect("extra", 1, "state_dict key 'gru.extra' is not part of a NerveNet");
  expect("nan", 1, "tensor input.bias holds NaN or infinity");
  expect("twin", 1, "pick one with --prefix");
  expect("twin_chosen", 0, "wrote");
  // A saved module knows its own steps and graph.
  expect("saved_steps", 1, "--propagation-steps 2 contradicts the saved module, which says 3");
  expect("saved_graph", 1, "--graph morphology contradicts the saved module, which says star");
  expect("verify_saved", 0, "verified: amorph and PyTorch agree");
  expect("verify_saved", 0, "walker, flipped walker, humanoid, star, line, single limb");
  expect("verify_bare_full", 0, "verified: amorph and PyTorch agree");

  LoadResult twin = Policy::load_file(dir + "/twin.amorph");
  ASSERT_TRUE(twin.ok()) << twin.message;
  EXPECT_EQ(twin.policy->config().output_squash, OutputSquash::kIdentity);
  EXPECT_EQ(twin.policy->metadata().role, "critic");
  LoadResult saved = Policy::load_file(dir + "/saved.amorph");
  ASSERT_TRUE(saved.ok()) << saved.message;
  ASSERT_NE(saved.policy->config().as<NerveNetConfig>(), nullptr);
  EXPECT_EQ(saved.policy->config().as<NerveNetConfig>()->graph, GraphKind::kStar);
  EXPECT_FLOAT_EQ(saved.policy->config().output_scale, 0.5f);
  LoadResult bare = Policy::load_file(dir + "/bare.amorph");
  ASSERT_TRUE(bare.ok()) << bare.message;
  ASSERT_NE(bare.policy->config().as<NerveNetConfig>(), nullptr);
  EXPECT_EQ(bare.policy->config().as<NerveNetConfig>()->graph, GraphKind::kFull);
  EXPECT_EQ(bare.policy->config().as<NerveNetConfig>()->propagation_steps, 1);
  EXPECT_EQ(bare.policy->config().output_squash, OutputSquash::kIdentity);
  // A failed conversion leaves nothing behind.
  EXPECT_FALSE(std::ifstream(dir + "/x.amorph").good());
  EXPECT_FALSE(std::ifstream(dir + "/x.amorph.tmp").good());
}

}  // namespace
}  // namespace amorph
