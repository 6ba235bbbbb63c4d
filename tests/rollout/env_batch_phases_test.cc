// EnvBatch phases and online slots: the phases called one by one (ApplyActions,
// GenerateCandidates, AdmitCandidates with nothing to admit, Observe) give exactly the fused Step;
// an online batch fed each episode's generated items one at a time gives exactly the generated
// batch; admitted proposer placements appear in the observation with their source and can be
// chosen. Exact comparisons only.
#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <cstring>
#include <map>

#include "core/candidates.h"
#include "core/item_source.h"
#include "rollout/batch_policy.h"
#include "rollout/env_batch.h"

namespace packtree::rollout {
namespace {

struct Trace {
  std::vector<int32_t> actions;
  std::vector<float> rewards;
  std::vector<uint8_t> dones;
  std::vector<float> features;
  std::vector<int32_t> offsets;
  std::vector<uint8_t> sources;
  std::vector<EpisodeStats> finished;
};

void RecordStep(const EnvBatch& env, const std::vector<int32_t>& actions, Trace* t) {
  const int32_t batch = env.size();
  t->actions.insert(t->actions.end(), actions.begin(), actions.end());
  t->rewards.insert(t->rewards.end(), env.rewards(), env.rewards() + batch);
  t->dones.insert(t->dones.end(), env.dones(), env.dones() + batch);
  const model::BatchObservation& ob = env.observation();
  t->features.insert(t->features.end(), ob.box_features.begin(),
                     ob.box_features.begin() + int64_t{ob.num_boxes} * model::kBoxFeatures);
  t->features.insert(t->features.end(), ob.cand_features.begin(),
                     ob.cand_features.begin() + int64_t{ob.num_candidates} * model::kCandFeatures);
  t->features.insert(t->features.end(), ob.item_features.begin(),
                     ob.item_features.begin() + int64_t{batch} * model::kItemFeatures);
  t->features.insert(t->features.end(), ob.positions.begin(),
                     ob.positions.begin() + int64_t{ob.num_nodes} * 3);
  t->offsets.insert(t->offsets.end(), ob.node_offsets.begin(), ob.node_offsets.end());
  t->sources.insert(t->sources.end(), ob.cand_source.begin(),
                    ob.cand_source.begin() + ob.num_candidates);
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
  EXPECT_EQ(a.sources, b.sources);
  ASSERT_EQ(a.finished.size(), b.finished.size());
  for (size_t i = 0; i < a.finished.size(); ++i) {
    EXPECT_EQ(a.finished[i].episode_id, b.finished[i].episode_id);
    EXPECT_EQ(a.finished[i].num_packed, b.finished[i].num_packed);
    EXPECT_EQ(a.finished[i].utilization, b.finished[i].utilization);
    EXPECT_EQ(a.finished[i].episode_return, b.finished[i].episode_return);
  }
}

enum class Mode { kFused, kPhased, kOnline };

Trace RunMode(const std::string& name, Mode mode, int32_t batch, int steps, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const Setting s = *NamedSetting(name);
  EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 13;
  o.grain = 4;
  o.online = mode == Mode::kOnline;
  EnvBatch env(s, o);
  RandomBatchPolicy policy(5);
  Trace t;
  std::map<int64_t, ItemSequence> sequences;  // online: the items each episode is fed
  std::vector<Item> items(batch);
  auto feed = [&] {
    while (env.num_awaiting() > 0) {
      for (int32_t b = 0; b < batch; ++b) {
        if (!env.awaiting_item(b)) continue;
        const int64_t id = env.episode_id(b);
        auto it = sequences.find(id);
        if (it == sequences.end())
          it = sequences.emplace(id, *GenerateSequence(s, o.seed, static_cast<uint64_t>(id))).first;
        const int32_t next = env.env(b).item_index() + 1;
        // Generated episodes of these settings end by a missing candidate, long before the end
        // of their sequence, so the online feed never runs out.
        ASSERT_LT(next, static_cast<int32_t>(it->second.size()));
        items[b] = it->second[next];
      }
      const Status st = env.Arrive(items.data());
      ASSERT_TRUE(st.ok()) << st.message();
    }
  };
  if (mode == Mode::kOnline) {
    EXPECT_EQ(env.GenerateCandidates().code(), StatusCode::kFailedPrecondition);
    EXPECT_TRUE(env.Reset().ok());
    EXPECT_EQ(env.num_awaiting(), batch);
    feed();
  } else {
    EXPECT_TRUE(env.Reset().ok());
    EXPECT_EQ(env.Arrive(items.data()).code(), StatusCode::kFailedPrecondition);
  }
  std::vector<int32_t> actions(batch);
  const std::vector<int32_t> no_offers(batch + 1, 0);
  for (int k = 0; k < steps; ++k) {
    EXPECT_TRUE(policy.Act(env, actions.data()).ok());
    switch (mode) {
      case Mode::kFused:
        EXPECT_TRUE(env.Step(actions.data()).ok());
        break;
      case Mode::kPhased:
        EXPECT_TRUE(env.ApplyActions(actions.data()).ok());
        EXPECT_TRUE(env.GenerateCandidates().ok());
        EXPECT_TRUE(env.AdmitCandidates(nullptr, no_offers.data()).ok());
        env.Observe();
        break;
      case Mode::kOnline:
        EXPECT_TRUE(env.Step(actions.data()).ok());
        EXPECT_EQ(env.num_awaiting(), batch);
        feed();
        break;
    }
    RecordStep(env, actions, &t);
  }
  t.finished = env.TakeFinished();
  return t;
}

class Phases : public ::testing::TestWithParam<std::string> {};

TEST_P(Phases, PhasesOneByOneAndOnlineSlotsMatchTheFusedStep) {
  const Trace fused = RunMode(GetParam(), Mode::kFused, 23, 110, 2);
  EXPECT_GT(fused.finished.size(), 23u);
  ExpectSame(fused, RunMode(GetParam(), Mode::kPhased, 23, 110, 2));
  ExpectSame(fused, RunMode(GetParam(), Mode::kPhased, 23, 110, 1));
  ExpectSame(fused, RunMode(GetParam(), Mode::kOnline, 23, 110, 2));
  ExpectSame(fused, RunMode(GetParam(), Mode::kOnline, 23, 110, 1));
  for (uint8_t v : fused.sources) ASSERT_EQ(v, 0);  // scheme candidates only
}

INSTANTIATE_TEST_SUITE_P(Presets, Phases,
                         ::testing::Values("pct-s1", "pct-s2", "zhao-cut2", "pct-c1"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n) c = c == '-' ? '_' : c;
                           return n;
                         });

TEST(Phases, AdmittedPlacementsAreObservedWithTheirSourceAndCanBeChosen) {
  const Setting s = *NamedSetting("pct-s1");
  EnvBatchOptions o;
  o.batch_size = 6;
  o.seed = 3;
  EnvBatch env(s, o);
  ASSERT_TRUE(env.Reset().ok());
  RandomBatchPolicy policy(2);
  std::vector<int32_t> actions(6);
  for (int k = 0; k < 4; ++k) {  // a few boxes in every bin
    ASSERT_TRUE(policy.Act(env, actions.data()).ok());
    ASSERT_TRUE(env.Step(actions.data()).ok());
  }
  // Slot b offers: a floating copy of its first candidate (rejected) and, for even slots, one
  // feasible placement that is not a candidate.
  std::vector<Box3> offers;
  std::vector<int32_t> offsets = {0};
  std::vector<Box3> wanted(6);
  std::vector<int32_t> before(6);
  for (int32_t b = 0; b < 6; ++b) {
    const Environment& e = env.env(b);
    const CandidateSet& c = e.candidates();
    before[b] = c.n;
    Box3 floating = c.placement(0);
    floating.z += 1;
    offers.push_back(floating);
    if (b % 2 == 0) {
      Workspace ws(s);
      for (const Box3& p : AllFeasiblePlacements(e.state(), e.current_item(), ws)) {
        bool known = false;
        for (int32_t i = 0; i < c.n && !known; ++i) known = c.placement(i) == p;
        if (!known) {
          wanted[b] = p;
          break;
        }
      }
      ASSERT_GT(wanted[b].l, 0) << "slot " << b << " has no feasible non-candidate";
      offers.push_back(wanted[b]);
    }
    offsets.push_back(static_cast<int32_t>(offers.size()));
  }
  std::vector<AdmitResult> results(offers.size());
  ASSERT_TRUE(
      env.AdmitCandidates(offers.data(), offsets.data(), CandidateSource::kProposer, results.data())
          .ok());
  env.Observe();
  const model::BatchObservation& ob = env.observation();
  for (int32_t b = 0; b < 6; ++b) {
    EXPECT_EQ(results[offsets[b]], AdmitResult::kNotLanded) << b;
    const int32_t n = env.env(b).candidates().n;
    ASSERT_EQ(ob.cand_offsets[b + 1] - ob.cand_offsets[b], n);
    for (int32_t i = 0; i < n; ++i) {
      const uint8_t expect = (b % 2 == 0 && i == n - 1) ? 1 : 0;
      EXPECT_EQ(ob.cand_source[ob.cand_offsets[b] + i], expect) << "slot " << b << " cand " << i;
    }
    if (b % 2 == 0) {
      EXPECT_EQ(results[offsets[b] + 1], AdmitResult::kAdmitted) << b;
      ASSERT_EQ(n, before[b] + 1);
      EXPECT_EQ(env.env(b).candidates().placement(n - 1), wanted[b]);
      const float* f = &ob.cand_features[(ob.cand_offsets[b] + n - 1) * model::kCandFeatures];
      EXPECT_EQ(f[0], wanted[b].x * (1.0f / 10));
      EXPECT_EQ(f[2], wanted[b].z * (1.0f / 10));
      actions[b] = n - 1;  // the policy picks the proposer's candidate
    } else {
      ASSERT_EQ(n, before[b]);
      actions[b] = 0;
    }
  }
  std::vector<int32_t> packed(6);
  for (int32_t b = 0; b < 6; ++b) packed[b] = env.env(b).num_packed();
  ASSERT_TRUE(env.Step(actions.data()).ok());
  for (int32_t b = 0; b < 6; b += 2) {
    if (env.dones()[b]) continue;  // the next item had no candidate: a new episode
    ASSERT_EQ(env.env(b).num_packed(), packed[b] + 1);
    EXPECT_EQ(env.env(b).state().box(packed[b]), wanted[b]) << "slot " << b;
  }
  // Admitting while a slot awaits an item (online, before Arrive) is refused with the slot named.
  EnvBatchOptions oo = o;
  oo.online = true;
  EnvBatch online(s, oo);
  ASSERT_TRUE(online.Reset().ok());
  std::vector<int32_t> one(7, 0);
  one[1] = one[2] = one[3] = one[4] = one[5] = one[6] = 1;
  const Status st = online.AdmitCandidates(offers.data(), one.data());
  EXPECT_EQ(st.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(st.message().find("slot 0 episode 0"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace packtree::rollout
