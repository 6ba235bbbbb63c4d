// Every committed model (models/*.h5, checkpoint schema version 1, both layouts of its positional
// counters) still loads, its counters become the named fields (slots, time split), and it plays
// exactly as it did when it was committed: the utilization of the
// first 20 test sequences (seed 1, the `packtree eval --seed 1` episodes) of its named setting is
// compared with values measured with the code of commit 1c05cd4, before the schema version 2.
// The comparison is exact (same code path, same summation order).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/evaluate.h"
#include "core/item_source.h"
#include "core/setting.h"
#include "model/checkpoint.h"
#include "model/model_spec.h"
#include "model/network_policy.h"
#include "train/config.h"

namespace packtree::train {
namespace {

using model::Checkpoint;
using model::LoadCheckpoint;
using model::LoadNetworkPolicy;

constexpr int kSequences = 20;

struct Expected {
  const char* file;
  std::vector<double> utilization;  // (kSequences)
};

// The version 1 counters layout of each committed model (docs/checkpoint_format.md): the first
// (ends at the wall time) or the second (with the time split).
const std::vector<std::pair<std::string, bool>>& ExpectedTimeSplit() {
  static const std::vector<std::pair<std::string, bool>> layouts = {
      {"pct-s1-10min.h5", false}, {"pct-s1.h5", false},  {"pct-s2.h5", false},
      {"pct-s3.h5", false},       {"seed-c1.h5", false}, {"seed-c2.h5", true},
      {"zhao-cut2.h5", true},     {"zhao-rs.h5", true},
  };
  return layouts;
}

// Measured at commit 1c05cd4 (schema version 1 reader) with this test's own loop.
const std::vector<Expected>& ExpectedModels() {
  static const std::vector<Expected> models = {
      {"pct-s1-10min.h5",
       {0.749,
        0.63800000000000001,
        0.61399999999999999,
        0.66500000000000004,
        0.70599999999999996,
        0.67000000000000004,
        0.82799999999999996,
        0.46400000000000002,
        0.74099999999999999,
        0.52300000000000002,
        0.65000000000000002,
        0.63400000000000001,
        0.80100000000000005,
        0.75,
        0.67500000000000004,
        0.68999999999999995,
        0.66900000000000004,
        0.71399999999999997,
        0.81899999999999995,
        0.628}},
      {"pct-s1.h5",
       {0.749,
        0.80700000000000005,
        0.72399999999999998,
        0.73999999999999999,
        0.751,
        0.75,
        0.82799999999999996,
        0.63800000000000001,
        0.74099999999999999,
        0.78600000000000003,
        0.81999999999999995,
        0.78400000000000003,
        0.68500000000000005,
        0.79000000000000004,
        0.73499999999999999,
        0.79800000000000004,
        0.66900000000000004,
        0.71399999999999997,
        0.86899999999999999,
        0.69399999999999995}},
      {"pct-s2.h5",
       {0.92000000000000004,
        0.80700000000000005,
        0.72399999999999998,
        0.88600000000000001,
        0.875,
        0.873,
        0.89400000000000002,
        0.83799999999999997,
        0.94399999999999995,
        0.90400000000000003,
        0.876,
        0.88400000000000001,
        0.91700000000000004,
        0.91400000000000003,
        0.877,
        0.84599999999999997,
        0.81899999999999995,
        0.89100000000000001,
        0.81899999999999995,
        0.86799999999999999}},
      {"pct-s3.h5",
       {0.78500000000000003,
        0.746,
        0.67200000000000004,
        0.76700000000000002,
        0.76700000000000002,
        0.86199999999999999,
        0.70499999999999996,
        0.63,
        0.76400000000000001,
        0.81999999999999995,
        0.77000000000000002,
        0.83599999999999997,
        0.76200000000000001,
        0.77300000000000002,
        0.70499999999999996,
        0.76700000000000002,
        0.76300000000000001,
        0.77200000000000002,
        0.75,
        0.68400000000000005}},
      {"seed-c1.h5",  // committed as seed-e1.h5, trained on seed-c1 (then named seed-e1)
       {0.60222500000000001, 0.70270200000000005, 0.52748799999999996, 0.60401700000000003,
        0.58315099999999997, 0.60002100000000003, 0.70635400000000004, 0.54747800000000002,
        0.67512399999999995, 0.63512199999999996, 0.60803399999999996, 0.57514699999999996,
        0.66392399999999996, 0.69410499999999997, 0.53531399999999996, 0.70179999999999998,
        0.63755300000000004, 0.66584299999999996, 0.71757300000000002, 0.66112899999999997}},
      {"seed-c2.h5",  // committed as seed-e2.h5
       {0.80045900000000003,
        0.67591000000000001,
        0.56159199999999998,
        0.68278899999999998,
        0.686585,
        0.73903099999999999,
        0.77043700000000004,
        0.61254699999999995,
        0.76563000000000003,
        0.75554500000000002,
        0.77670399999999995,
        0.75580199999999997,
        0.66392399999999996,
        0.69410499999999997,
        0.75441100000000005,
        0.63170800000000005,
        0.57778099999999999,
        0.730931,
        0.71757300000000002,
        0.66112899999999997}},
      // Trained at 925142e (before the schema change); measured from the placements of
      // `packtree eval --setting NAME --policy models/NAME.h5 --count 20 --seed 1 --dump` there.
      {"zhao-cut2.h5",
       {0.81200000000000006, 0.71799999999999997, 0.72199999999999998, 0.78500000000000003,
        0.95499999999999996, 0.77000000000000002, 0.86399999999999999, 0.39000000000000001,
        0.78000000000000003, 0.53800000000000003, 0.83799999999999997, 0.56999999999999995,
        0.82399999999999995, 0.54800000000000004, 0.72199999999999998, 0.53600000000000003,
        0.80800000000000005, 0.90600000000000003, 0.66800000000000004, 0.624}},
      // Trained at 31bd910 (schema version 2); measured from the placements of
      // `packtree eval --setting NAME --policy models/NAME.h5 --count 20 --seed 1 --threads 1
      // --dump`, each utilization = placed volume / bin volume (printed with %.17g).
      // Trained at 799cc62 (CUT-1 ties in random order), measured as zhao-cut2-o6.h5 below.
      {"zhao-cut1.h5",
       {0.78800000000000003,
        0.67400000000000004,
        0.68500000000000005,
        0.92500000000000004,
        1,
        0.745,
        0.81999999999999995,
        0.89600000000000002,
        0.90500000000000003,
        0.68000000000000005,
        0.68799999999999994,
        0.82499999999999996,
        0.71999999999999997,
        0.874,
        0.34999999999999998,
        0.65600000000000003,
        0.77600000000000002,
        0.77600000000000002,
        0.78400000000000003,
        0.59999999999999998}},
      {"zhao-cut2-o6.h5",
       {0.81200000000000006,
        0.75800000000000001,
        0.82799999999999996,
        0.78500000000000003,
        0.95499999999999996,
        0.69999999999999996,
        0.63800000000000001,
        0.75,
        0.88,
        0.84999999999999998,
        0.83799999999999997,
        0.79000000000000004,
        0.82399999999999995,
        0.81999999999999995,
        0.78200000000000003,
        0.59999999999999998,
        0.86199999999999999,
        0.84999999999999998,
        0.748,
        0.84399999999999997}},
      {"zhao-rs-o6.h5",
       {0.84199999999999997,
        0.77900000000000003,
        0.86599999999999999,
        0.90000000000000002,
        0.71599999999999997,
        0.78700000000000003,
        0.67600000000000005,
        0.60999999999999999,
        0.73599999999999999,
        0.34200000000000003,
        0.85899999999999999,
        0.81200000000000006,
        0.72699999999999998,
        0.747,
        0.755,
        0.76900000000000002,
        0.86399999999999999,
        0.83799999999999997,
        0.78400000000000003,
        0.56799999999999995}},
      {"zhao-rs.h5",
       {0.68400000000000005,
        0.67500000000000004,
        0.72599999999999998,
        0.51100000000000001,
        0.621,
        0.60099999999999998,
        0.54600000000000004,
        0.47499999999999998,
        0.65600000000000003,
        0.68100000000000005,
        0.58699999999999997,
        0.57299999999999995,
        0.57799999999999996,
        0.504,
        0.28399999999999997,
        0.45500000000000002,
        0.66000000000000003,
        0.64300000000000002,
        0.68899999999999995,
        0.69099999999999995}},
  };
  return models;
}

std::string ModelsDir() {
  const char* src = std::getenv("PACKTREE_SOURCE_DIR");
  return src ? std::string(src) + "/models" : std::string();
}

// The utilization of the first kSequences test episodes of `path` on its named setting, played
// as `packtree eval --setting NAME --policy PATH --seed 1` plays them.
std::vector<double> Evaluate(const std::string& path) {
  StatusOr<Checkpoint> c = LoadCheckpoint(path);
  EXPECT_TRUE(c.ok()) << c.status().message();
  if (!c.ok()) return {};
  StatusOr<TrainConfig> config = TrainConfig::FromJson(c->config_json, path);
  EXPECT_TRUE(config.ok()) << config.status().message();
  if (!config.ok()) return {};
  // The model layer reads the same model keys from the config as the trainer does.
  StatusOr<model::ModelConfig> keys = model::ModelConfig::FromJson(c->config_json, path);
  EXPECT_TRUE(keys.ok()) << keys.status().message();
  if (!keys.ok()) return {};
  const model::ModelConfig& trained = *config;
  EXPECT_EQ(keys->setting, trained.setting);
  EXPECT_EQ(keys->setting_overrides, trained.setting_overrides);
  EXPECT_EQ(keys->setting_definition, trained.setting_definition);
  EXPECT_EQ(keys->setting_renamed_from, trained.setting_renamed_from);
  EXPECT_EQ(keys->encoder, trained.encoder);
  EXPECT_EQ(keys->lambda, trained.lambda);
  EXPECT_EQ(keys->dim, trained.dim);
  EXPECT_EQ(keys->embed_hidden, trained.embed_hidden);
  EXPECT_EQ(keys->ff_hidden, trained.ff_hidden);
  EXPECT_EQ(keys->value_hidden, trained.value_hidden);
  StatusOr<Setting> setting = NamedSetting(config->setting);
  EXPECT_TRUE(setting.ok()) << setting.status().message();
  if (!setting.ok()) return {};
  StatusOr<std::unique_ptr<Policy>> policy = LoadNetworkPolicy(path, *setting);
  EXPECT_TRUE(policy.ok()) << policy.status().message();
  if (!policy.ok()) return {};
  Environment env(*setting);
  std::vector<double> out;
  for (int k = 0; k < kSequences; ++k) {
    StatusOr<ItemSequence> seq = GenerateSequence(*setting, 1, k);
    EXPECT_TRUE(seq.ok());
    StatusOr<EpisodeResult> r = RunEpisode(env, **policy, *seq, TestEpisodeSeed(1, k), false);
    EXPECT_TRUE(r.ok()) << r.status().message();
    out.push_back(r.ok() ? r->utilization : -1.0);
  }
  return out;
}

std::string Listing(const std::string& file, const std::vector<double>& v) {
  std::string s = "      {\"" + file + "\",\n       {";
  char buf[40];
  for (size_t i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.17g", v[i]);
    s += (i ? (i % 4 == 0 ? ",\n        " : ", ") : "") + std::string(buf);
  }
  return s + "}},\n";
}

TEST(ModelMigration, EveryCommittedModelEvaluatesAsBefore) {
  const std::string dir = ModelsDir();
  if (dir.empty()) GTEST_SKIP() << "PACKTREE_SOURCE_DIR not set (run through ctest)";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".h5") files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty()) << dir << " holds no .h5 model";
  std::string listing;
  for (const std::string& file : files) {
    SCOPED_TRACE(file);
    // The version 1 counters become the named fields: one slot per environment, each with the
    // actions of its in-flight episode, and the wall time (with its split in the second layout).
    StatusOr<Checkpoint> c = LoadCheckpoint(dir + "/" + file);
    ASSERT_TRUE(c.ok()) << c.status().message();
    StatusOr<TrainConfig> config = TrainConfig::FromJson(c->config_json, file);
    ASSERT_TRUE(config.ok()) << config.status().message();
    EXPECT_EQ(c->slot_episodes.size(), static_cast<size_t>(config->num_envs));
    EXPECT_EQ(c->slot_actions.size(), static_cast<size_t>(config->num_envs));
    int64_t started = 0;
    for (int64_t k : c->slot_episodes) started += k;
    EXPECT_GT(started, 0);
    EXPECT_LE(started, c->episodes);
    EXPECT_GT(c->wall_ms, 0);
    const bool split = c->rollout_ms > 0;
    const auto& layouts = ExpectedTimeSplit();
    auto layout = std::find_if(layouts.begin(), layouts.end(),
                               [&](const auto& e) { return e.first == file; });
    if (layout != layouts.end()) {
      EXPECT_EQ(split, layout->second);
      if (!split) {
        EXPECT_EQ(c->split_since_ms, c->wall_ms);
        EXPECT_EQ(c->update_ms, 0);
      } else {
        EXPECT_LT(c->rollout_ms + c->update_ms + c->validation_ms, c->wall_ms);
      }
    }
    const std::vector<double> got = Evaluate(dir + "/" + file);
    listing += Listing(file, got);
    const auto& models = ExpectedModels();
    auto it = std::find_if(models.begin(), models.end(),
                           [&](const Expected& e) { return file == e.file; });
    if (it == models.end()) {
      ADD_FAILURE() << "no expected values for " << file << " (a new model: measure and add it)";
      continue;
    }
    EXPECT_EQ(got, it->utilization);
  }
  if (HasFailure()) std::printf("measured values:\n%s", listing.c_str());
}

}  // namespace
}  // namespace packtree::train
