// EnvBatch: bit-identical results for 1, 2 and 4 threads and the serial path; alignment with the
// core Environment stepping each episode alone; observation layout. Exact comparisons only.
#include "rollout/env_batch.h"

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <cstring>
#include <map>

#include "core/heuristics.h"
#include "rollout/batch_policy.h"

namespace packtree::rollout {
namespace {

// Everything a run produces, for bitwise comparison.
struct Trace {
  std::vector<int32_t> actions;
  std::vector<float> rewards;
  std::vector<uint8_t> dones;
  std::vector<float> features;
  std::vector<int32_t> offsets;
  std::vector<EpisodeStats> finished;
  std::map<int64_t, std::vector<int32_t>> episode_actions;  // completed episodes only
};

Trace RunBatch(const std::string& setting_name, int32_t batch, int steps, bool parallel,
               int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const Setting s = *NamedSetting(setting_name);
  EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 11;
  o.parallel = parallel;
  o.grain = 4;
  EnvBatch env(s, o);
  RandomBatchPolicy policy(5);
  Trace t;
  EXPECT_TRUE(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  std::map<int64_t, std::vector<int32_t>> running;
  for (int k = 0; k < steps; ++k) {
    EXPECT_TRUE(policy.Act(env, actions.data()).ok());
    std::vector<int64_t> ids(batch);
    for (int32_t b = 0; b < batch; ++b) {
      ids[b] = env.episode_id(b);
      running[ids[b]].push_back(actions[b]);
    }
    Status st = env.Step(actions.data());
    EXPECT_TRUE(st.ok()) << st.message();
    for (int32_t b = 0; b < batch; ++b)
      if (env.dones()[b]) {
        t.episode_actions[ids[b]] = running[ids[b]];
        running.erase(ids[b]);
      }
    t.actions.insert(t.actions.end(), actions.begin(), actions.end());
    t.rewards.insert(t.rewards.end(), env.rewards(), env.rewards() + batch);
    t.dones.insert(t.dones.end(), env.dones(), env.dones() + batch);
    const model::BatchObservation& ob = env.observation();
    t.features.insert(t.features.end(), ob.box_features.begin(),
                      ob.box_features.begin() + int64_t{ob.num_boxes} * model::kBoxFeatures);
    t.features.insert(t.features.end(), ob.cand_features.begin(),
                      ob.cand_features.begin() + int64_t{ob.num_candidates} * model::kCandFeatures);
    t.features.insert(t.features.end(), ob.positions.begin(),
                      ob.positions.begin() + int64_t{ob.num_nodes} * 3);
    t.offsets.insert(t.offsets.end(), ob.node_offsets.begin(), ob.node_offsets.end());
  }
  t.finished = env.TakeFinished();
  return t;
}

void ExpectSame(const Trace& a, const Trace& b) {
  EXPECT_EQ(a.actions, b.actions);
  ASSERT_EQ(a.rewards.size(), b.rewards.size());
  EXPECT_EQ(0, std::memcmp(a.rewards.data(), b.rewards.data(), a.rewards.size() * sizeof(float)));
  EXPECT_EQ(a.dones, b.dones);
  ASSERT_EQ(a.features.size(), b.features.size());
  EXPECT_EQ(0,
            std::memcmp(a.features.data(), b.features.data(), a.features.size() * sizeof(float)));
  EXPECT_EQ(a.offsets, b.offsets);
  ASSERT_EQ(a.finished.size(), b.finished.size());
  for (size_t i = 0; i < a.finished.size(); ++i) {
    EXPECT_EQ(a.finished[i].episode_id, b.finished[i].episode_id);
    EXPECT_EQ(a.finished[i].utilization, b.finished[i].utilization);
    EXPECT_EQ(a.finished[i].episode_return, b.finished[i].episode_return);
  }
}

class EnvBatchSettings : public ::testing::TestWithParam<std::string> {};

TEST_P(EnvBatchSettings, BitIdenticalAcrossThreadCountsAndTheSerialPath) {
  const Trace serial = RunBatch(GetParam(), 37, 120, false, 1);
  EXPECT_GT(serial.finished.size(), 37u);  // several auto-resets happened
  ExpectSame(serial, RunBatch(GetParam(), 37, 120, true, 1));
  ExpectSame(serial, RunBatch(GetParam(), 37, 120, true, 2));
  ExpectSame(serial, RunBatch(GetParam(), 37, 120, true, 4));
}

TEST_P(EnvBatchSettings, EveryFinishedEpisodeReplaysAloneIdentically) {
  const Setting s = *NamedSetting(GetParam());
  const Trace t = RunBatch(GetParam(), 16, 150, true, 2);
  ASSERT_FALSE(t.episode_actions.empty());
  std::map<int64_t, EpisodeStats> stats;
  for (const auto& f : t.finished) stats[f.episode_id] = f;
  int replayed = 0;
  for (const auto& [id, actions] : t.episode_actions) {
    auto placements = ReplayEpisode(s, 11, id, actions);
    ASSERT_TRUE(placements.ok()) << placements.status().message();
    ASSERT_EQ(static_cast<int32_t>(placements->size()), stats[id].num_packed) << "episode " << id;
    int64_t volume = 0;
    for (const Box3& b : *placements) volume += b.Volume();
    EXPECT_EQ(static_cast<double>(volume) / s.BinVolume(), stats[id].utilization);
    ++replayed;
  }
  EXPECT_GT(replayed, 16);
}

INSTANTIATE_TEST_SUITE_P(Presets, EnvBatchSettings,
                         ::testing::Values("pct-s1", "pct-s2", "pct-c1", "zhao-cut2", "seed-c2",
                                           "seed-e1"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n) c = c == '-' ? '_' : c;
                           return n;
                         });

TEST(EnvBatch, ObservationMatchesTheStates) {
  const Setting s = *NamedSetting("pct-s3");
  EnvBatchOptions o;
  o.batch_size = 8;
  EnvBatch env(s, o);
  ASSERT_TRUE(env.Reset().ok());
  RandomBatchPolicy policy(1);
  std::vector<int32_t> actions(8);
  for (int k = 0; k < 15; ++k) {
    ASSERT_TRUE(policy.Act(env, actions.data()).ok());
    ASSERT_TRUE(env.Step(actions.data()).ok());
  }
  const model::BatchObservation& ob = env.observation();
  std::vector<int> seen(ob.num_nodes, 0);
  for (int32_t b = 0; b < 8; ++b) {
    const Environment& e = env.env(b);
    ASSERT_EQ(ob.box_offsets[b + 1] - ob.box_offsets[b], e.num_packed());
    ASSERT_EQ(ob.cand_offsets[b + 1] - ob.cand_offsets[b], e.candidates().n);
    ASSERT_EQ(ob.node_offsets[b + 1] - ob.node_offsets[b], e.num_packed() + e.candidates().n + 1);
    for (int32_t i = 0; i < e.num_packed(); ++i) {
      const Box3 x = e.state().box(i);
      const float* f = &ob.box_features[(ob.box_offsets[b] + i) * model::kBoxFeatures];
      EXPECT_EQ(f[0], x.x * (1.0f / 10));  // features are scaled by the reciprocal side
      EXPECT_EQ(f[5], x.z2() * (1.0f / 10));
      EXPECT_EQ(f[6], e.state().density(i));
      const int32_t node = ob.box_node[ob.box_offsets[b] + i];
      EXPECT_EQ(node, ob.node_offsets[b] + i);
      EXPECT_EQ(ob.positions[node * 3 + 2], x.z + 0.5f * x.h);
      ++seen[node];
    }
    for (int32_t i = 0; i < e.candidates().n; ++i) {
      const float* f = &ob.cand_features[(ob.cand_offsets[b] + i) * model::kCandFeatures];
      EXPECT_EQ(f[2], e.candidates().z[i] * (1.0f / 10));
      ++seen[ob.cand_node[ob.cand_offsets[b] + i]];
    }
    EXPECT_EQ(ob.item_features[b * model::kItemFeatures + 3], e.current_item().density);
    ++seen[ob.item_node[b]];
  }
  for (int v : seen) EXPECT_EQ(v, 1);  // every node row written exactly once
}

TEST(EnvBatch, HeuristicAdapterAndMemoryPerEpisode) {
  const Setting s = *NamedSetting("pct-s2");
  EnvBatchOptions o;
  o.batch_size = 64;
  EnvBatch env(s, o);
  ASSERT_TRUE(env.Reset().ok());
  CorePolicyAdapter policy(std::move(MakeHeuristic("first-fit", s)).value(), 3);
  std::vector<int32_t> actions(64);
  for (int k = 0; k < 60; ++k) {
    ASSERT_TRUE(policy.Act(env, actions.data()).ok());
    ASSERT_TRUE(env.Step(actions.data()).ok());
  }
  EXPECT_FALSE(env.TakeFinished().empty());
  EXPECT_LE(env.MemoryBytesPerEpisode(), 64 * 1024) << env.MemoryBytesPerEpisode();
}

TEST(EnvBatch, BadActionIsReportedWithSlotAndEpisode) {
  const Setting s = *NamedSetting("pct-s1");
  EnvBatchOptions o;
  o.batch_size = 4;
  EnvBatch env(s, o);
  ASSERT_TRUE(env.Reset().ok());
  std::vector<int32_t> actions = {0, 0, 100000, 0};
  const Status st = env.Step(actions.data());
  EXPECT_EQ(st.code(), StatusCode::kOutOfRange);
  EXPECT_NE(st.message().find("slot 2 episode 2"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace packtree::rollout
