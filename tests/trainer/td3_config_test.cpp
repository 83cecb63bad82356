// The training configuration's field table: every settable field round-trips through its text
// (what a checkpoint stores and a resume reads back), bad values are refused naming the field,
// and the env-list syntax of the command line.
#include <gtest/gtest.h>

#include "amorph/trainer/train_config.h"

namespace amorph::trainer {
namespace {

TEST(Td3Config, EverySettableFieldRoundTripsThroughItsText) {
  TrainConfig a = small_config();
  // Values away from every default, so that a field that does not reach its member shows.
  ASSERT_EQ(set_field(a, "d_model", "32"), "");
  ASSERT_EQ(set_field(a, "encoder_scale", "2.5"), "");
  ASSERT_EQ(set_field(a, "layers", "4"), "");
  ASSERT_EQ(set_field(a, "heads", "4"), "");
  ASSERT_EQ(set_field(a, "lr", "0.000123"), "");
  ASSERT_EQ(set_field(a, "tau", "0.005"), "");
  ASSERT_EQ(set_field(a, "start_timesteps", "1e4"), "");
  ASSERT_EQ(set_field(a, "continue_finished_envs", "0"), "");
  ASSERT_EQ(set_field(a, "norm_first", "1"), "");
  ASSERT_EQ(set_field(a, "recompute_kinematics", "true"), "");
  ASSERT_EQ(set_field(a, "seed", "123456789"), "");
  EXPECT_EQ(a.start_timesteps, 10000);
  EXPECT_EQ(a.actor.transformer().norm_placement, NormPlacement::kPreNorm);
  EXPECT_TRUE(a.env_options.recompute_kinematics_after_step);
  TrainConfig b = paper_config();
  b.envs = a.envs;
  b.preset = a.preset;
  for (const ConfigField& f : config_fields(a)) {
    if (f.settable) {
      ASSERT_EQ(set_field(b, f.key, f.value), "") << f.key;
    }
  }
  EXPECT_TRUE(config_differences(a, b).empty());
  for (const std::string& d : config_differences(a, b)) ADD_FAILURE() << d;
}

TEST(Td3Config, DModelSetsTheEncoderScaleUnlessOverridden) {
  TrainConfig c = paper_config();
  ASSERT_EQ(set_field(c, "d_model", "64"), "");
  EXPECT_FLOAT_EQ(c.actor.transformer().encoder_scale, 8.0f);
  ASSERT_EQ(set_field(c, "encoder_scale", "3"), "");
  EXPECT_FLOAT_EQ(c.actor.transformer().encoder_scale, 3.0f);
}

TEST(Td3Config, BadValuesAreRefusedNamingTheField) {
  TrainConfig c = paper_config();
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"lr", "fast"}, {"tau", "2"}, {"batch_size", "0"}, {"policy_freq", "1.5"},
           {"final_norm", "maybe"}, {"discount", "nan"}, {"max_episode_steps", "-3"}}) {
    const std::string why = set_field(c, key, value);
    EXPECT_NE(why.find(key), std::string::npos) << key << ": " << why;
    EXPECT_NE(why.find(value), std::string::npos) << key << ": " << why;
  }
  EXPECT_NE(set_field(c, "no_such_field", "1").find("unknown"), std::string::npos);
  EXPECT_NE(set_field(c, "features_per_token", "21").find("derived"), std::string::npos);
  // Nothing above changed the configuration.
  EXPECT_TRUE(config_differences(c, paper_config()).empty());
}

TEST(Td3Config, ValidateNamesWhatIsWrong) {
  TrainConfig c = paper_config();
  EXPECT_NE(validate(c).find("no training envs"), std::string::npos);
  c.envs = {"walker_2_main"};
  EXPECT_EQ(validate(c), "");
  c.actor.transformer().heads = 3;
  EXPECT_NE(validate(c).find("heads"), std::string::npos);
}

TEST(Td3Config, EnvListsSplitOnCommasOrSemicolons) {
  EXPECT_EQ(parse_env_list("a,b,,c"), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(parse_env_list("walker:left1,right1;hopper_3"),
            (std::vector<std::string>{"walker:left1,right1", "hopper_3"}));
  EXPECT_EQ(parse_env_list(""), std::vector<std::string>{});
  EXPECT_EQ(parse_env_list("one"), std::vector<std::string>{"one"});
}

}  // namespace
}  // namespace amorph::trainer
