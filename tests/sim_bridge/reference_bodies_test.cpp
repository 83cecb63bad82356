// The 43 reference bodies: each named morphology compiles to the model the reference's file of
// that name compiles to (every physics array of mjModel, names, options) and follows the same
// 300-step trajectory, to 1e-9 relative. The expected figures were written from the reference's
// own files (tests/data/reference_bodies; tests/README.md says how), not from our generator.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"
#include "support/model_figures.h"
#include "support/temp_dir.h"

namespace amorph::sim {
namespace {

constexpr double kRelative = 1e-9;

test::ModelFigures expected_figures(const std::string& name) {
  const std::string path = std::string(AMORPH_REFERENCE_FIGURES) + "/" + name + ".figures";
  std::ifstream in(path);
  EXPECT_TRUE(in) << "no reference figures at " << path;
  std::ostringstream text;
  text << in.rdbuf();
  test::ModelFigures f;
  std::string error;
  EXPECT_TRUE(test::parse_figures(text.str(), &f, &error)) << path << ": " << error;
  return f;
}

class ReferenceBody : public ::testing::TestWithParam<std::string> {};

TEST_P(ReferenceBody, CompilesToTheReferenceModelAndTrajectory) {
  const std::optional<Morphology> m = find_morphology(GetParam());
  ASSERT_TRUE(m);
  EnvResult env = Env::create(*m, 1);
  ASSERT_TRUE(env.ok()) << env.error;
  const test::ModelFigures expected = expected_figures(GetParam());
  ASSERT_GT(expected.numbers.size(), 100u);
  EXPECT_EQ(test::compare_figures(expected, test::model_figures(env.env->model()), kRelative), "");
}

INSTANTIATE_TEST_SUITE_P(All43, ReferenceBody, ::testing::ValuesIn(morphology_names()),
                         [](const auto& info) { return info.param; });

TEST(ReferenceBodies, EveryNamedMorphologyHasFigures) { EXPECT_EQ(morphology_names().size(), 43u); }

// A folder laid out as the reference's: xmls/NAME.xml whose ../../misc/ includes are absent.
class ReferenceFolder {
 public:
  ReferenceFolder() { std::filesystem::create_directories(dir_.path() + "/environments/xmls"); }
  std::string write(const std::string& name, const std::string& text) const {
    return dir_.write("environments/xmls/" + name, text);
  }
  const std::string& root() const { return dir_.path(); }

 private:
  testing::TempDir dir_{"amorph_reference_bodies_test"};
};

void replace_all(std::string& text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
}

// Our body written the way the reference's files are: the three rendering includes, materials on
// the geoms, and the hopper feet's x written as a quotient.
std::string in_reference_form(const Morphology& m) {
  std::string text = m.mjcf;
  const size_t open = text.find('>') + 1;
  text.insert(open,
              "\n  <include file=\"../../misc/skybox.xml\" />"
              "\n  <include file=\"../../misc/visual.xml\" />"
              "\n  <include file=\"../../misc/materials.xml\" />");
  replace_all(text, "<geom conaffinity=\"0\"", "<geom material=\"self\" conaffinity=\"0\"");
  replace_all(text, "name=\"floor\"", "material=\"grid\" name=\"floor\"");
  replace_all(text, "pos=\"0.065 ", "pos=\"0.13/2 ");
  return text;
}

TEST_P(ReferenceBody, ItsReferenceFileLoadsAsTheSameBodyAndTask) {
  const std::optional<Morphology> named = find_morphology(GetParam());
  ASSERT_TRUE(named);
  ReferenceFolder folder;
  const std::string text = in_reference_form(*named);
  const std::string path = folder.write(GetParam() + ".xml", text);
  std::string error;
  const std::optional<Morphology> file = resolve_morphology(path, &error);
  ASSERT_TRUE(file) << error;
  EXPECT_EQ(file->rules_source, GetParam() + " (file name)");
  EXPECT_EQ(file->family, named->family);
  EXPECT_EQ(file->smp_flipped, named->smp_flipped);
  EXPECT_EQ(file->rules.min_height, named->rules.min_height);
  EXPECT_EQ(file->rules.max_height, named->rules.max_height);
  EXPECT_EQ(file->limb_types.size(), named->limb_types.size());
  EXPECT_GE(file->load_notes.size(), 3u);  // three includes left out, materials dropped
  const bool quotient = text.find("0.13/2") != std::string::npos;
  bool noted_quotient = false;
  for (const std::string& note : file->load_notes)
    noted_quotient |= note.find("0.13/2 as 0.065") != std::string::npos;
  EXPECT_EQ(noted_quotient, quotient);

  EnvResult from_file = Env::create(*file, 7), from_name = Env::create(*named, 7);
  ASSERT_TRUE(from_file.ok()) << from_file.error;
  ASSERT_TRUE(from_name.ok()) << from_name.error;
  EXPECT_EQ(test::compare_figures(expected_figures(GetParam()),
                                  test::model_figures(from_file.env->model()), kRelative),
            "");
  // The same tokens, rewards and ends, step for step, from the same seed and actions.
  Env& a = *from_file.env;
  Env& b = *from_name.env;
  ASSERT_EQ(a.limbs(), b.limbs());
  ASSERT_EQ(a.features_per_limb(), b.features_per_limb());
  a.reset();
  b.reset();
  std::vector<float> actions(a.limbs()), ta(a.limbs() * a.features_per_limb()), tb(ta.size());
  for (int t = 0; t < 200; ++t) {
    for (int i = 0; i < a.limbs(); ++i) actions[i] = static_cast<float>(test::figure_action(i, t));
    const StepResult ra = a.step(actions.data()), rb = b.step(actions.data());
    ASSERT_EQ(ra.reward, rb.reward) << "step " << t;
    ASSERT_EQ(ra.terminated, rb.terminated) << "step " << t;
    a.observe(ta.data());
    b.observe(tb.data());
    ASSERT_EQ(ta, tb) << "step " << t;
    if (ra.done()) {
      a.reset();
      b.reset();
    }
  }
}

TEST(ReferenceFiles, WhatIsNotToleratedIsAnError) {
  ReferenceFolder folder;
  const Morphology walker = *find_morphology("walker_2_main");
  std::string text = walker.mjcf;
  text.insert(text.find('>') + 1, "<include file=\"parts/legs.xml\"/>");
  std::string error;
  EXPECT_FALSE(resolve_morphology(folder.write("walker_2_main.xml", text), &error));
  EXPECT_NE(error.find("included file 'parts/legs.xml' not found"), std::string::npos) << error;

  // An include that is there is read in, and the file compiles from its own path.
  std::filesystem::create_directories(folder.root() + "/environments/xmls/parts");
  folder.write("parts/legs.xml", "<mujoco><option timestep=\"0.002\"/></mujoco>");
  const std::optional<Morphology> with_include =
      resolve_morphology(folder.write("walker_2_main.xml", text), &error);
  ASSERT_TRUE(with_include) << error;
  EXPECT_FALSE(with_include->source_path.empty());
  ASSERT_TRUE(Env::create(*with_include, 1).ok());

  const std::string fifo = folder.root() + "/fifo.xml";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_FALSE(resolve_morphology(fifo, &error));
  EXPECT_NE(error.find("not a regular file"), std::string::npos) << error;

  const std::string big = folder.root() + "/big.xml";
  {
    std::ofstream out(big, std::ios::binary);  // sparse: 32 MiB, over the 16 MiB limit
    out.seekp((32 << 20) - 1);
    out.put('x');
  }
  EXPECT_FALSE(resolve_morphology(big, &error));
  EXPECT_NE(error.find("over the"), std::string::npos) << error;
}

TEST(ReferenceFiles, AFileNamedLikeABodyButDifferentSaysSo) {
  ReferenceFolder folder;
  std::string error;
  // walker_5_main's body saved as walker_7_main.xml: the name's rules must not apply.
  const std::optional<Morphology> m = resolve_morphology(
      folder.write("walker_7_main.xml", find_morphology("walker_5_main")->mjcf), &error);
  ASSERT_TRUE(m) << error;
  EXPECT_EQ(m->rules_source, "walker_5_main (same body tree)");
  ASSERT_EQ(m->load_notes.size(), 1u);
  EXPECT_NE(m->load_notes[0].find("named like 'walker_7_main' but its body tree differs"),
            std::string::npos);
}

}  // namespace
}  // namespace amorph::sim
