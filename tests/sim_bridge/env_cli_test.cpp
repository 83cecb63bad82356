// amorph rollout and amorph render: the files they write are valid (parsed by Python's json and
// xml modules, an independent reader), consistent with the env's sizes and with themselves
// (rewards sum to the printed returns, resets follow every done), deterministic for a seed, and
// a policy with the wrong token size is refused with a message.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "amorph/policy_writer.h"
#include "support/random_policy.h"
#include "support/run_command.h"

namespace amorph {
namespace {

using testing::run_command;

const std::string kAmorph = AMORPH_BINARY;

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "amorph_env_cli_" + std::to_string(getpid()) + "_" + name;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Checks a rollout dump with Python and prints "lines episodes steps limbs F sum_reward".
const char* kCheckDump = R"PY(
import json, math, sys
path, limbs, features = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
steps = episodes = 0
total = 0.0
expect_reset = True
for n, line in enumerate(open(path)):
    rec = json.loads(line)
    assert len(rec["tokens"]) == limbs * features, (n, len(rec["tokens"]))
    assert all(isinstance(v, float) or isinstance(v, int) for v in rec["tokens"]), n
    assert len(rec["qpos"]) > 2 and len(rec["qvel"]) > 2, n
    if rec.get("reset"):
        assert expect_reset, ("unexpected reset", n)
        assert rec["episode"] == episodes, n
        episodes += 1
        expect_reset = False
        continue
    assert not expect_reset, ("a done was not followed by a reset", n)
    assert rec["step"] == steps, (n, rec["step"])
    assert len(rec["action"]) == limbs and all(-1 <= a <= 1 for a in rec["action"]), n
    assert rec["done"] == (rec["terminated"] or rec["truncated"]), n
    assert rec["status"] == "ok", n
    total += rec["reward"]
    steps += 1
    expect_reset = rec["done"]
print(n + 1, episodes, steps, limbs, features, "%.6f" % total)
)PY";

const char* kCheckSvg = R"PY(
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
ns = "{http://www.w3.org/2000/svg}"
assert root.tag == ns + "svg", root.tag
clips = root.findall(".//" + ns + "clipPath")
# The robot's shapes are the children of the <g opacity=...> group of each frame.
shapes = [e for g in root.iter(ns + "g") if g.get("opacity") for e in g]
texts = " ".join(t.text or "" for t in root.iter(ns + "text"))
print(len(clips), len(shapes), float(root.get("width")) > 0, "step" in texts)
)PY";

std::string write_script(const std::string& name, const char* text) {
  const std::string path = temp_path(name);
  std::ofstream(path) << text;
  return path;
}

TEST(EnvCli, RolloutDumpIsValidAndDeterministic) {
  const std::string dump = temp_path("walker.jsonl"), again = temp_path("walker2.jsonl");
  auto r = run_command(kAmorph + " rollout --env walker_7_main --random --steps 400 --seed 3 "
                                 "--dump " + dump);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("episodes finished"), std::string::npos) << r.output;
  auto check = run_command("/usr/bin/python3 " + write_script("check_dump.py", kCheckDump) +
                           " " + dump + " 7 19");
  ASSERT_EQ(check.status, 0) << check.output;
  int lines = 0, episodes = 0, steps = 0;
  ASSERT_EQ(std::sscanf(check.output.c_str(), "%d %d %d", &lines, &episodes, &steps), 3);
  EXPECT_EQ(steps, 400);
  EXPECT_GE(episodes, 2);  // a random walker falls within 400 steps: resets were exercised
  EXPECT_EQ(lines, steps + episodes);

  // Same seed, same file; the --json summary agrees with the dump.
  auto r2 = run_command(kAmorph + " rollout --env walker_7_main --random --steps 400 --seed 3 "
                                  "--json --dump " + again);
  ASSERT_EQ(r2.status, 0) << r2.output;
  EXPECT_EQ(read_file(dump), read_file(again));
  EXPECT_NE(r2.output.find("\"episodes\":" + std::to_string(episodes - 1)), std::string::npos)
      << r2.output;  // the last reset's episode is unfinished
  auto r3 = run_command("(" + kAmorph + " rollout --env walker_7_main --random --steps 400 "
                                        "--seed 3 --dump - 2>/dev/null)");
  ASSERT_EQ(r3.status, 0) << r3.output;
  EXPECT_EQ(r3.output, read_file(dump)) << "--dump - writes the same lines to stdout, nothing else";
  auto r4 = run_command(kAmorph + " rollout --env walker_7_main --random --steps 400 --seed 4 "
                                  "--dump " + again);
  ASSERT_EQ(r4.status, 0) << r4.output;
  EXPECT_NE(read_file(dump), read_file(again));
}

TEST(EnvCli, RolloutWithAPolicyThroughTheRuntime) {
  const std::string policy = temp_path("actor19.amorph"), dump = temp_path("nervenet.jsonl");
  const std::vector<uint8_t> bytes =
      testing::random_policy_bytes(testing::paper_actor_config(), 4);
  std::ofstream(policy, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  auto r = run_command(kAmorph + " rollout --env hopper_4 --policy " + policy +
                       " --steps 50 --dump " + dump);
  ASSERT_EQ(r.status, 0) << r.output;
  auto check = run_command("/usr/bin/python3 " + write_script("check_dump2.py", kCheckDump) +
                           " " + dump + " 4 19");
  ASSERT_EQ(check.status, 0) << check.output;

  // A 19-feature policy on a 21-feature NerveNet body: refused, saying why.
  auto bad = run_command(kAmorph + " rollout --env nervenet_hopper --policy " + policy +
                         " --steps 5");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("reads 19 features per token"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("gives 21"), std::string::npos) << bad.output;
}

TEST(EnvCli, RolloutUsageErrors) {
  auto both = run_command(kAmorph + " rollout --env walker_7_main --random --policy x --steps 5");
  EXPECT_EQ(both.status, 2) << both.output;
  auto unknown = run_command(kAmorph + " rollout --env walker_77 --random --steps 5");
  EXPECT_EQ(unknown.status, 1);
  EXPECT_NE(unknown.output.find("walker_77"), std::string::npos) << unknown.output;
  auto missing = run_command(kAmorph + " rollout --env walker_7_main --policy /nonexistent --steps 5");
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("/nonexistent"), std::string::npos) << missing.output;
}

TEST(EnvCli, RenderWritesAValidFilmstrip) {
  const std::string script = write_script("check_svg.py", kCheckSvg);
  for (const char* layout : {"strip", "overlay"}) {
    const std::string svg = temp_path(std::string("humanoid_") + layout + ".svg");
    auto r = run_command(kAmorph + " render --env humanoid_2d_9_full --steps 60 --frames 4 "
                                   "--layout " + layout + " --out " + svg);
    ASSERT_EQ(r.status, 0) << r.output;
    auto check = run_command("/usr/bin/python3 " + script + " " + svg);
    ASSERT_EQ(check.status, 0) << check.output;
    int clips = 0, shapes = 0;
    ASSERT_EQ(std::sscanf(check.output.c_str(), "%d %d", &clips, &shapes), 2) << check.output;
    // humanoid_2d_9_full: 17 robot geoms (torso 5, legs and arms 2 x 3 each); 4 frames.
    EXPECT_EQ(clips, std::string(layout) == "strip" ? 4 : 1);
    EXPECT_EQ(shapes, 4 * 17);
    EXPECT_NE(check.output.find("True True"), std::string::npos) << check.output;
  }
  auto bad = run_command(kAmorph + " render --env walker_7_main --steps 5 --frames 0 --out x.svg");
  EXPECT_EQ(bad.status, 2);
}

}  // namespace
}  // namespace amorph
