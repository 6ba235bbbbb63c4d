// What a checkpoint was trained on: TrainConfig's setting_definition, the old names of renamed
// presets (seed-e1/e2 -> seed-c1/c2), and the notes eval prints when they differ.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "core/evaluate.h"
#include "core/item_source.h"
#include "train/config.h"
#include "train/network.h"

namespace packtree::train {
namespace {

std::string SourceDir() {
  const char* d = std::getenv("PACKTREE_SOURCE_DIR");
  return d != nullptr ? d : ".";
}

bool Contains(const std::vector<std::string>& notes, const std::string& part) {
  for (const auto& n : notes)
    if (n.find(part) != std::string::npos) return true;
  return false;
}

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

// models/seed-c1.h5 was trained (and committed) as seed-e1 before the rename. On seed-c1 it is
// quiet and plays exactly as it did as seed-e1; on the new seed-e1 it says what it was trained on.
TEST(SettingDefinition, TheRenamedCommittedPolicySaysSoOnTheNewSeedE1) {
  const std::string path = SourceDir() + "/models/seed-c1.h5";
  Setting c1 = *NamedSetting("seed-c1");
  ASSERT_TRUE(ApplyOverride(c1, "capacity.max_candidates=50").ok());  // its training cap
  std::vector<std::string> notes;
  StatusOr<std::unique_ptr<Policy>> p = LoadNetworkPolicy(path, c1, &notes);
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_TRUE(notes.empty()) << notes.front();

  Setting e1 = *NamedSetting("seed-e1");
  ASSERT_TRUE(ApplyOverride(e1, "capacity.max_candidates=50").ok());
  ASSERT_TRUE(LoadNetworkPolicy(path, e1, &notes).ok());
  EXPECT_TRUE(Contains(notes, "was trained on seed-c1 and is evaluated on seed-e1"));
  EXPECT_TRUE(Contains(notes,
                       "was trained on seed-e1 as defined before that name went to the "
                       "seed paper's Table 1 environment"));
  EXPECT_TRUE(Contains(notes, "sides 10..50 step 10"));

  // The same decisions as before the rename: the first 4 test sequences (eval --seed 1) at the
  // default cap of 100 gave 0.609108 with the binary built before it (eval --setting seed-e1
  // --policy models/seed-e1.h5 --count 4 --seed 1 --threads 1).
  Setting c1_100 = *NamedSetting("seed-c1");
  StatusOr<std::unique_ptr<Policy>> q = LoadNetworkPolicy(path, c1_100, nullptr);
  ASSERT_TRUE(q.ok());
  Environment env(c1_100);
  std::vector<EpisodeResult> results;
  for (uint64_t k = 0; k < 4; ++k) {
    StatusOr<EpisodeResult> r =
        RunEpisode(env, **q, *GenerateSequence(c1_100, 1, k), TestEpisodeSeed(1, k), false, false);
    ASSERT_TRUE(r.ok()) << r.status().message();
    results.push_back(*r);
  }
  EXPECT_NEAR(Summarize(results).mean_utilization, 0.609108, 5e-7);
}

TEST(SettingDefinition, AnOverrideAtEvaluationIsReported) {
  const std::string path = SourceDir() + "/models/pct-s1.h5";
  Setting s = *NamedSetting("pct-s1");
  ASSERT_TRUE(ApplyOverride(s, "capacity.max_candidates=50").ok());
  ASSERT_TRUE(ApplyOverride(s, "stability=zhao-area").ok());
  std::vector<std::string> notes;
  ASSERT_TRUE(LoadNetworkPolicy(path, s, &notes).ok());
  EXPECT_TRUE(Contains(notes, "stability pct-massflow")) << (notes.empty() ? "" : notes.front());
  EXPECT_TRUE(
      Contains(notes, "it is evaluated on bin 10x10x10, 2 orientations, stability zhao-area"));
}

}  // namespace
}  // namespace packtree::train
