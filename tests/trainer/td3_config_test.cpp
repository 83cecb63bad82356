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

TEST(Td3Config, SmpSettingsRoundTripAndOnlyTheRunsArchitecturesAreAccepted) {
  EXPECT_EQ(preset_config("paper", "smp")->td3.grad_clip, -1);  // the SMP scripts clip nothing
  TrainConfig a = *preset_config("small", "smp");
  EXPECT_STREQ(a.actor.architecture_name(), "smp");
  ASSERT_EQ(set_field(a, "messages", "top_down"), "");
  ASSERT_EQ(set_field(a, "graph", "star"), "");
  ASSERT_EQ(set_field(a, "msg_dim", "12"), "");
  ASSERT_EQ(set_field(a, "max_children", "5"), "");
  ASSERT_EQ(set_field(a, "mlp_hidden2", "33"), "");
  EXPECT_NE(set_field(a, "graph", "full"), "");  // SMP passes messages along trees
  EXPECT_NE(set_field(a, "messages", "sideways"), "");
  const std::string refused = set_field(a, "d_model", "32");
  EXPECT_NE(refused.find("setting of the transformer architecture"), std::string::npos) << refused;
  // Replayed as a checkpoint does: a transformer preset, then the stored fields in order.
  TrainConfig b = paper_config();
  b.preset = a.preset;
  for (const ConfigField& f : config_fields(a)) {
    if (f.settable) {
      ASSERT_EQ(set_field(b, f.key, f.value), "") << f.key;
    }
  }
  EXPECT_TRUE(config_differences(a, b).empty());
  for (const std::string& d : config_differences(a, b)) ADD_FAILURE() << d;
  // A transformer and an SMP configuration differ in their architecture's settings.
  const auto diff = config_differences(paper_config(), *preset_config("paper", "smp"));
  bool names_arch = false, names_d_model = false;
  for (const std::string& d : diff) {
    names_arch = names_arch || d.rfind("arch:", 0) == 0;
    names_d_model = names_d_model || d.rfind("d_model:", 0) == 0;
  }
  EXPECT_TRUE(names_arch && names_d_model);
  EXPECT_FALSE(preset_config("paper", "lstm").has_value());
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
