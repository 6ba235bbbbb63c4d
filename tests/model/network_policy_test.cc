// NetworkPolicy from a checkpoint without the trainer: the notes LoadNetworkPolicy gives when the
// evaluation setting differs from the training one (renamed presets, overrides, the cap), and
// the errors for a checkpoint whose config the model cannot build (naming file and field).
#include "model/network_policy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "core/evaluate.h"
#include "core/item_source.h"
#include "model/checkpoint.h"
#include "tests/model/files.h"

namespace packtree::model {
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

// models/seed-c1.h5 was trained (and committed) as seed-e1 before the rename. On seed-c1 it is
// quiet and plays exactly as it did as seed-e1; on the new seed-e1 it says what it was trained on.
TEST(NetworkPolicyNotes, TheRenamedCommittedPolicySaysSoOnTheNewSeedE1) {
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

TEST(NetworkPolicyNotes, AnOverrideAtEvaluationIsReported) {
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

// A committed checkpoint with its config edited: the model reads only its own keys, so a config
// the model cannot build is refused naming the file and the field, and a wrong size is caught.
TEST(NetworkPolicy, ACheckpointWhoseConfigTheModelCannotBuildNamesFileAndField) {
  StatusOr<Checkpoint> c = LoadCheckpoint(SourceDir() + "/models/pct-s1.h5");
  ASSERT_TRUE(c.ok()) << c.status().message();
  const std::string dir = testing::TempDir("network_policy");
  const Setting s = *NamedSetting("pct-s1");
  Checkpoint bad = *c;
  bad.config_json = R"({"setting": "pct-s1", "encoder": "transformer"})";
  ASSERT_TRUE(SaveCheckpoint(dir + "/bad.h5", bad).ok());
  StatusOr<std::unique_ptr<Policy>> p = LoadNetworkPolicy(dir + "/bad.h5", s);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().message(), dir +
                                      "/bad.h5: config field 'encoder' must be sw-gan, gat or "
                                      "reference, not 'transformer'");
  Checkpoint wide = *c;
  wide.config_json = R"({"setting": "pct-s1", "dim": 32, "some_trainer_key": 1})";
  ASSERT_TRUE(SaveCheckpoint(dir + "/wide.h5", wide).ok());
  p = LoadNetworkPolicy(dir + "/wide.h5", s);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find(dir + "/wide.h5: "), std::string::npos);
  EXPECT_NE(p.status().message().find("parameters, the network of its config has"),
            std::string::npos)
      << p.status().message();
}

TEST(NetworkPolicy, DecidesTheGreedyCandidateOfTheNetwork) {
  StatusOr<Checkpoint> c = LoadCheckpoint(SourceDir() + "/models/pct-s1.h5");
  ASSERT_TRUE(c.ok()) << c.status().message();
  StatusOr<ModelConfig> config = ModelConfig::FromJson(c->config_json, "pct-s1.h5");
  ASSERT_TRUE(config.ok());
  const ModelSpec spec = *ModelSpec::FromConfig(*config);
  const Setting s = *NamedSetting("pct-s1");
  auto params = std::make_shared<const std::vector<float>>(c->params);
  NetworkPolicy policy(spec, s, params, "pct-s1");
  PolicyModel m(spec, s, 1, false);
  BatchObservation obs;
  AllocateObservation(1, s.capacity.max_items, s.capacity.max_candidates, &obs);
  Environment env(s);
  ASSERT_TRUE(env.Reset(*GenerateSequence(s, 1, 0), 1).ok());
  Rng rng(1);
  for (int step = 0; step < 5 && !env.done(); ++step) {
    const int32_t nb = env.num_packed(), nc = env.candidates().n;
    LayoutObservation(1, &nb, &nc, &obs);
    WriteStateRows(s.bin, 0, View(env), &obs);
    std::vector<float> lp(nc), v(1);
    m.Forward(params->data(), obs, lp.data(), v.data(), false);
    const Decision d = policy.Decide(env, rng);
    EXPECT_EQ(d.candidate,
              static_cast<int32_t>(std::max_element(lp.begin(), lp.end()) - lp.begin()));
    ASSERT_TRUE(env.Step(d.candidate).ok());
  }
}

}  // namespace
}  // namespace packtree::model
