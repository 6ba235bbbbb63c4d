// What a checkpoint was trained on: TrainConfig's setting_definition and the old names of renamed
// presets (seed-e1/e2 -> seed-c1/c2). The notes eval prints when they differ:
// tests/model/network_policy_test.cc.
#include <gtest/gtest.h>

#include <string>
#include <utility>

#include "core/setting.h"
#include "train/config.h"

namespace packtree::train {
namespace {

TEST(SettingDefinition, ToJsonRecordsTheResolvedDefinitionAndFromJsonKeepsIt) {
  TrainConfig c;
  c.setting = "seed-e1";
  c.setting_overrides = {"stability=none"};
  const std::string json = c.ToJson();
  StatusOr<TrainConfig> back = TrainConfig::FromJson(json, "test");
  ASSERT_TRUE(back.ok()) << back.status().message();
  Setting expected = *NamedSetting("seed-e1");
  ASSERT_TRUE(ApplyOverride(expected, "stability=none").ok());
  EXPECT_EQ(back->setting_definition, expected.Definition());
  EXPECT_EQ(back->setting, "seed-e1");  // a config with a definition is never renamed
  EXPECT_TRUE(back->setting_renamed_from.empty());
  EXPECT_TRUE(back->Validate().ok()) << back->Validate().message();
}

TEST(SettingDefinition, OldConfigsOnRenamedPresetsMapToTheirNewNames) {
  for (auto [old_name, new_name] :
       {std::pair<std::string, std::string>{"seed-e1", "seed-c1"}, {"seed-e2", "seed-c2"}}) {
    StatusOr<TrainConfig> c =
        TrainConfig::FromJson("{\"setting\": \"" + old_name + "\"}", "old.json");
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c->setting, new_name);
    EXPECT_EQ(c->setting_renamed_from, old_name);
  }
  StatusOr<TrainConfig> s1 = TrainConfig::FromJson("{\"setting\": \"pct-s1\"}", "old.json");
  ASSERT_TRUE(s1.ok());
  EXPECT_EQ(s1->setting, "pct-s1");
  EXPECT_TRUE(s1->setting_renamed_from.empty());
}

TEST(SettingDefinition, ValidateRefusesAConfigWhoseSettingChangedMeaning) {
  TrainConfig c;
  c.setting = "seed-e1";
  c.setting_definition = NamedSetting("seed-c1")->Definition();
  Status st = c.Validate();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("config field 'setting_definition'"), std::string::npos)
      << st.message();
  EXPECT_NE(st.message().find("the preset changed"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace packtree::train
