// Online episodes and decision phases (core/environment.h):
//  - the same sequences played the sequence way (Reset(items) + Step/StepPlacement, the loop
//    RunEpisode ran before the online mode) and the online way (ResetOnline + Arrive + a decision
//    applied without feeding) give the same candidates, placements, rewards and utilization, bit
//    for bit, and RunEpisode (now an online feed) agrees with both;
//  - the online episode end and the errors a caller can cause (Status, never an abort);
//  - admitting explicit placements: a feasible one becomes a candidate with source = proposer that
//    a policy can pick and step; infeasible, unstable and duplicate ones are rejected; the
//    capacity cap holds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/evaluate.h"
#include "core/heuristics.h"
#include "core/item_source.h"
#include "core/random.h"
#include "core/setting.h"

namespace packtree {
namespace {

uint64_t Bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

struct Trace {
  std::vector<Box3> placements;
  std::vector<uint64_t> reward_bits;
  std::vector<int32_t> item_index;
  std::vector<std::vector<int32_t>> candidates;  // per decision: every column of every candidate
  std::vector<std::vector<float>> descriptors;   // per decision: support, gap
  uint64_t utilization_bits = 0, return_bits = 0;
  int32_t num_packed = 0;
  int32_t end_index = 0;
  bool ended_without_candidate = false;
};

void Record(const Environment& env, Trace* t) {
  const CandidateSet& c = env.candidates();
  std::vector<int32_t> row;
  std::vector<float> d;
  for (int32_t i = 0; i < c.n; ++i) {
    row.insert(row.end(),
               {c.x[i], c.y[i], c.z[i], c.l[i], c.w[i], c.h[i], c.orientation[i], c.source[i]});
    d.insert(d.end(), {c.support[i], c.gap[i]});
  }
  row.push_back(c.feasible_total);
  t->candidates.push_back(std::move(row));
  t->descriptors.push_back(std::move(d));
  t->item_index.push_back(env.item_index());
}

void Finish(const Environment& env, Trace* t) {
  t->utilization_bits = Bits(env.utilization());
  t->return_bits = Bits(env.episode_return());
  t->num_packed = env.num_packed();
  t->end_index = env.item_index();
}

// The sequence way, exactly the loop RunEpisode ran before the online mode existed.
Trace PlaySequence(const Setting& s, Policy& policy, const ItemSequence& items, uint64_t seed) {
  Environment env(s);
  Trace t;
  EXPECT_TRUE(env.Reset(items, seed).ok());
  Rng rng(seed, 1);
  while (!env.done()) {
    Record(env, &t);
    const Decision d = policy.Decide(env, rng);
    StatusOr<StepResult> r =
        d.candidate >= 0 ? env.Step(d.candidate) : env.StepPlacement(d.placement, true);
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (!r.ok()) break;
    t.placements.push_back(r->placement);
    t.reward_bits.push_back(Bits(r->reward));
  }
  t.ended_without_candidate = env.num_packed() < static_cast<int32_t>(items.size());
  Finish(env, &t);
  return t;
}

// The online way: one item at a time.
Trace PlayOnline(const Setting& s, Policy& policy, const ItemSequence& items, uint64_t seed) {
  Environment env(s);
  Trace t;
  env.ResetOnline(seed);
  EXPECT_TRUE(env.awaiting_item());
  EXPECT_EQ(env.item_index(), -1);
  Rng rng(seed, 1);
  for (const Item& item : items) {
    Status st = env.Arrive(item);
    EXPECT_TRUE(st.ok()) << st.message();
    if (env.done()) {
      t.ended_without_candidate = true;
      EXPECT_EQ(env.current_item(), item);  // the item that could not be placed
      break;
    }
    EXPECT_EQ(env.phase(), EnvPhase::kShowing);
    Record(env, &t);
    StatusOr<StepResult> r = ApplyPolicyDecision(env, policy, rng);
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (!r.ok()) break;
    EXPECT_FALSE(r->done);
    EXPECT_TRUE(env.awaiting_item());
    t.placements.push_back(r->placement);
    t.reward_bits.push_back(Bits(r->reward));
  }
  if (!env.done()) env.EndEpisode();
  EXPECT_TRUE(env.done());
  Finish(env, &t);
  return t;
}

void ExpectSame(const Trace& a, const Trace& b, const std::string& what) {
  EXPECT_EQ(a.placements, b.placements) << what;
  EXPECT_EQ(a.reward_bits, b.reward_bits) << what;
  EXPECT_EQ(a.item_index, b.item_index) << what;
  EXPECT_EQ(a.candidates, b.candidates) << what;
  ASSERT_EQ(a.descriptors.size(), b.descriptors.size()) << what;
  for (size_t k = 0; k < a.descriptors.size(); ++k) {
    ASSERT_EQ(a.descriptors[k].size(), b.descriptors[k].size()) << what;
    EXPECT_EQ(0, std::memcmp(a.descriptors[k].data(), b.descriptors[k].data(),
                             a.descriptors[k].size() * sizeof(float)))
        << what << " decision " << k;
  }
  EXPECT_EQ(a.utilization_bits, b.utilization_bits) << what;
  EXPECT_EQ(a.return_bits, b.return_bits) << what;
  EXPECT_EQ(a.num_packed, b.num_packed) << what;
  EXPECT_EQ(a.end_index, b.end_index) << what;
  EXPECT_EQ(a.ended_without_candidate, b.ended_without_candidate) << what;
}

Setting Named(const std::string& name, std::vector<std::string> overrides = {}) {
  auto s = NamedSetting(name);
  EXPECT_TRUE(s.ok()) << name;
  Setting out = s.ok() ? *s : Setting{};
  for (const auto& o : overrides) EXPECT_TRUE(ApplyOverride(out, o).ok()) << o;
  return out;
}

struct Case {
  std::string label;
  Setting setting;
  std::string policy;
  int sequences;
};

std::vector<Case> Cases() {
  std::vector<Case> c;
  for (const std::string p : {"first-fit", "lsah", "random"}) {
    c.push_back({"pct-s1 " + p, Named("pct-s1"), p, 12});
    c.push_back({"pct-s2 " + p, Named("pct-s2"), p, 12});
    c.push_back({"zhao-cut2 " + p, Named("zhao-cut2"), p, 12});
    c.push_back({"pct-c1 " + p, Named("pct-c1"), p, 3});  // 1000 units a side
  }
  // Interception (reservoir draws from the episode Rng) and the other item sources and rules.
  c.push_back({"pct-s3 fc cap 8 random",
               Named("pct-s3", {"scheme=fc", "capacity.max_candidates=8"}), "random", 10});
  c.push_back({"pct-c2 ems cap 10 first-fit",
               Named("pct-c2", {"scheme=ems", "capacity.max_candidates=10"}), "first-fit", 3});
  c.push_back(
      {"seed-e2 com-hull first-fit", Named("seed-e2", {"stability=com-hull"}), "first-fit", 4});
  c.push_back({"zhao-cut1 cp bmf", Named("zhao-cut1", {"scheme=cp"}), "bmf", 8});
  c.push_back({"pct-s2 dbl", Named("pct-s2"), "dbl", 6});
  return c;
}

TEST(Online, FeedingOneItemAtATimeMatchesTheSequencePathBitForBit) {
  int64_t decisions = 0, episodes = 0;
  for (const Case& c : Cases()) {
    auto policy = MakeHeuristic(c.policy, c.setting);
    ASSERT_TRUE(policy.ok()) << c.label << ": " << policy.status().message();
    for (int k = 0; k < c.sequences; ++k) {
      auto items = GenerateSequence(c.setting, 77, k);
      ASSERT_TRUE(items.ok()) << items.status().message();
      const uint64_t seed = 1000 + k;
      const std::string what = c.label + " sequence " + std::to_string(k);
      const Trace seq = PlaySequence(c.setting, **policy, *items, seed);
      const Trace online = PlayOnline(c.setting, **policy, *items, seed);
      ASSERT_FALSE(seq.placements.empty()) << what;
      ExpectSame(seq, online, what);
      // RunEpisode (an online feed) gives the same episode.
      Environment env(c.setting);
      auto r = RunEpisode(env, **policy, *items, seed, /*record_placements=*/true);
      ASSERT_TRUE(r.ok()) << r.status().message();
      EXPECT_EQ(r->placements, seq.placements) << what;
      EXPECT_EQ(Bits(r->utilization), seq.utilization_bits) << what;
      EXPECT_EQ(Bits(r->episode_return), seq.return_bits) << what;
      EXPECT_EQ(r->num_packed, seq.num_packed) << what;
      decisions += static_cast<int64_t>(seq.placements.size());
      ++episodes;
    }
  }
  std::printf("[online] %lld episodes, %lld decisions compared\n", (long long)episodes,
              (long long)decisions);
}

TEST(Online, ASequenceShorterThanTheEpisodeEndsWhenExhausted) {
  const Setting s = Named("pct-s2");
  const ItemSequence items = {{{2, 2, 2}}, {{3, 3, 3}}, {{1, 2, 3}}};
  auto policy = MakeHeuristic("first-fit", s);
  ASSERT_TRUE(policy.ok());
  const Trace seq = PlaySequence(s, **policy, items, 5);
  const Trace online = PlayOnline(s, **policy, items, 5);
  EXPECT_EQ(seq.num_packed, 3);
  EXPECT_FALSE(seq.ended_without_candidate);
  ExpectSame(seq, online, "short");
}

TEST(Online, EpisodeEndsAtTheFirstItemWithoutACandidate) {
  const Setting s = Named("pct-s1");  // 10^3, 2 orientations (the height is kept)
  Environment env(s);
  env.ResetOnline(3);
  ASSERT_TRUE(env.Arrive({{10, 10, 6}}).ok());
  ASSERT_EQ(env.candidates().n, 1);
  ASSERT_TRUE(env.ApplyDecision(0).ok());
  ASSERT_TRUE(env.Arrive({{10, 10, 4}}).ok());
  ASSERT_FALSE(env.done());
  ASSERT_TRUE(env.ApplyDecision(0).ok());
  EXPECT_DOUBLE_EQ(env.utilization(), 1.0);
  ASSERT_TRUE(env.Arrive({{1, 1, 1}}).ok());  // the bin is full: no candidate
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.phase(), EnvPhase::kDone);
  EXPECT_EQ(env.num_packed(), 2);
  EXPECT_EQ(env.item_index(), 2);
  EXPECT_EQ(env.current_item().size, (Size3{1, 1, 1}));
  const Status again = env.Arrive({{1, 1, 1}});
  EXPECT_EQ(again.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(again.message().find("finished episode"), std::string::npos) << again.message();
  // A new episode starts clean.
  env.ResetOnline(4);
  EXPECT_TRUE(env.awaiting_item());
  EXPECT_EQ(env.num_packed(), 0);
  EXPECT_EQ(env.episode_return(), 0.0);
}

TEST(Online, CallerErrorsAreStatusesAndChangeNothing) {
  const Setting s = Named("pct-s1");
  Environment env(s);
  env.ResetOnline(9);
  // A decision before any item.
  auto early = env.Step(0);
  EXPECT_EQ(early.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(early.status().message().find("no item is shown"), std::string::npos);
  EXPECT_EQ(env.AdmitCandidates(nullptr, 0).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(env.GenerateSchemeCandidates().code(), StatusCode::kFailedPrecondition);
  // Items that fit no orientation of the bin, or are degenerate.
  const Status big = env.Arrive({{11, 2, 2}});
  EXPECT_EQ(big.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(big.message().find("item 0 (11x2x2) is larger than the bin 10x10x10"),
            std::string::npos)
      << big.message();
  EXPECT_EQ(env.Arrive({{0, 2, 2}}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(env.Arrive({{2, 2, 2}, -1.0f}).code(), StatusCode::kInvalidArgument);
  // pct-s1 keeps the height (2 orientations): 2x2x11 fits no allowed orientation.
  EXPECT_EQ(env.Arrive({{2, 2, 11}}).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(env.awaiting_item());
  EXPECT_EQ(env.item_index(), -1);
  // A valid item, then a second one without a step.
  ASSERT_TRUE(env.Arrive({{2, 3, 4}}).ok());
  const CandidateSet before = env.candidates();
  const Status twice = env.Arrive({{1, 1, 1}});
  EXPECT_EQ(twice.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(twice.message().find("item 0 (2x3x4) was given and is not placed yet"),
            std::string::npos)
      << twice.message();
  EXPECT_EQ(env.current_item().size, (Size3{2, 3, 4}));
  EXPECT_EQ(env.candidates().n, before.n);
  EXPECT_EQ(env.GenerateSchemeCandidates().code(), StatusCode::kFailedPrecondition);
  // A bad candidate index and a bad explicit placement.
  EXPECT_EQ(env.Step(before.n).status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ(env.StepPlacement({0, 0, 0, 1, 1, 1}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(env.num_packed(), 0);
  ASSERT_TRUE(env.Step(0).ok());  // online: Step places and waits for the next item
  EXPECT_TRUE(env.awaiting_item());
  EXPECT_EQ(env.candidates().n, 0);
  EXPECT_EQ(env.num_packed(), 1);
  // A sequence episode feeds itself.
  Environment seq(s);
  ASSERT_TRUE(seq.Reset({{{2, 2, 2}}, {{3, 3, 3}}}, 1).ok());
  EXPECT_FALSE(seq.online());
  EXPECT_EQ(seq.SetNextItem({{1, 1, 1}}).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(env.SetNextItemFromSequence().code(), StatusCode::kFailedPrecondition);
  // The phases of a sequence episode, called one by one.
  ASSERT_TRUE(seq.ApplyDecision(0).ok());
  EXPECT_TRUE(seq.awaiting_item());
  ASSERT_TRUE(seq.SetNextItemFromSequence().ok());
  EXPECT_EQ(seq.phase(), EnvPhase::kItemArrived);
  ASSERT_TRUE(seq.GenerateSchemeCandidates().ok());
  EXPECT_EQ(seq.phase(), EnvPhase::kShowing);
  auto last = seq.ApplyDecision(0);
  ASSERT_TRUE(last.ok());
  EXPECT_TRUE(last->done);  // the sequence is exhausted
  EXPECT_EQ(seq.item_index(), 1);
}

// ---- admission ----

// A placement of the current item that is feasible (stable, landed, in the bin) and not among
// the scheme's candidates, from the brute force; false if there is none.
bool FeasibleNonCandidate(const Environment& env, Box3* out) {
  Workspace ws(env.setting());
  const CandidateSet& c = env.candidates();
  for (const Box3& p : AllFeasiblePlacements(env.state(), env.current_item(), ws)) {
    bool known = false;
    for (int32_t i = 0; i < c.n && !known; ++i) known = c.placement(i) == p;
    if (!known) {
      *out = p;
      return true;
    }
  }
  return false;
}

TEST(Admit, AFeasiblePlacementBecomesAProposerCandidateThatCanBeStepped) {
  for (const std::string name : {"pct-s1", "pct-s2", "zhao-cut2"}) {
    const Setting s = Named(name);
    const Setting fc = Named(name, {"scheme=fc", "capacity.max_candidates=1000"});
    auto items = GenerateSequence(s, 5, 0);
    ASSERT_TRUE(items.ok());
    Environment env(s), grid(fc);
    env.ResetOnline(1);
    grid.ResetOnline(1);
    int admitted_steps = 0;
    for (size_t k = 0; k < items->size() && admitted_steps < 6; ++k) {
      ASSERT_TRUE(env.Arrive((*items)[k]).ok());
      if (env.done()) break;
      ASSERT_TRUE(grid.Arrive((*items)[k]).ok());
      for (int32_t i = 0; i < env.candidates().n; ++i)
        EXPECT_EQ(env.candidates().source[i], static_cast<uint8_t>(CandidateSource::kScheme));
      Box3 p;
      int32_t pick = 0;
      if (FeasibleNonCandidate(env, &p) && env.candidates().n < s.capacity.max_candidates) {
        const int32_t n0 = env.candidates().n, total0 = env.candidates().feasible_total;
        AdmitResult result;
        auto n = env.AdmitCandidates(&p, 1, CandidateSource::kProposer, &result);
        ASSERT_TRUE(n.ok()) << n.status().message();
        EXPECT_EQ(*n, 1) << name << " " << ToString(result);
        EXPECT_EQ(result, AdmitResult::kAdmitted);
        const CandidateSet& c = env.candidates();
        ASSERT_EQ(c.n, n0 + 1);
        EXPECT_EQ(c.feasible_total, total0 + 1);
        EXPECT_EQ(c.placement(n0), p);
        EXPECT_EQ(c.source[n0], static_cast<uint8_t>(CandidateSource::kProposer));
        EXPECT_TRUE(IsAllowedOrientation((*items)[k].size, p.size(), s.orientation_count));
        EXPECT_EQ(Orient((*items)[k].size, c.orientation[n0]), p.size());
        // Its fit descriptors are the ones the full-coordinate scheme computes for it.
        bool found = false;
        const CandidateSet& g = grid.candidates();
        for (int32_t i = 0; i < g.n; ++i)
          if (g.placement(i) == p) {
            found = true;
            EXPECT_EQ(g.support[i], c.support[n0]);
            EXPECT_EQ(g.gap[i], c.gap[n0]);
            EXPECT_EQ(g.orientation[i], c.orientation[n0]);
          }
        EXPECT_TRUE(found) << name << ": the brute force's placement is not an fc candidate";
        // Offering it again is a duplicate.
        EXPECT_EQ(*env.AdmitCandidates(&p, 1, CandidateSource::kProposer, &result), 0);
        EXPECT_EQ(result, AdmitResult::kDuplicate);
        pick = n0;
        ++admitted_steps;
      }
      auto r = env.ApplyDecision(pick);
      ASSERT_TRUE(r.ok()) << r.status().message();
      EXPECT_EQ(r->placement, env.state().box(env.num_packed() - 1));
      ASSERT_TRUE(grid.ApplyPlacement(r->placement, true).ok());
    }
    EXPECT_GT(admitted_steps, 0) << name;
  }
}

TEST(Admit, InfeasibleUnstableAndBadPlacementsAreRejected) {
  const Setting s = Named("pct-s1");  // pct-massflow, 2 orientations
  auto items = GenerateSequence(s, 8, 2);
  ASSERT_TRUE(items.ok());
  Environment env(s);
  env.ResetOnline(2);
  int unstable = 0;
  for (size_t k = 0; k < items->size(); ++k) {
    ASSERT_TRUE(env.Arrive((*items)[k]).ok());
    if (env.done()) break;
    const Item& item = env.current_item();
    const PackingState& st = env.state();
    Workspace ws(s);
    const std::vector<Box3> all = AllFeasiblePlacements(st, item, ws);
    auto feasible = [&](const Box3& b) {
      return std::find(all.begin(), all.end(), b) != all.end();
    };
    const int32_t n0 = env.candidates().n;
    std::vector<Box3> offers;
    std::vector<AdmitResult> expect;
    const Size3 d = item.size;
    offers.push_back({-1, 0, 0, d.l, d.w, d.h});
    expect.push_back(AdmitResult::kOutsideBin);
    offers.push_back({s.bin.l - d.l + 1, 0, 0, d.l, d.w, d.h});
    expect.push_back(AdmitResult::kOutsideBin);
    const int32_t z0 = st.LandingHeight(0, 0, d.l, d.w);
    offers.push_back({0, 0, z0 + 1, d.l, d.w, d.h});  // floating
    expect.push_back(AdmitResult::kNotLanded);
    if (z0 > 0) {
      offers.push_back({0, 0, z0 - 1, d.l, d.w, d.h});  // inside the pile
      expect.push_back(AdmitResult::kNotLanded);
    }
    if (d.l != d.h) {  // pct-s1 keeps the height: lying the item on its side is not allowed
      offers.push_back({0, 0, st.LandingHeight(0, 0, d.h, d.w), d.h, d.w, d.l});
      expect.push_back(AdmitResult::kBadOrientation);
    }
    offers.push_back({0, 0, z0, d.l + 1, d.w, d.h});
    expect.push_back(AdmitResult::kBadOrientation);
    // Every landed in-bin position the brute force rejects is too high or unstable.
    for (int32_t x = 0; x + d.l <= s.bin.l; ++x)
      for (int32_t y = 0; y + d.w <= s.bin.w; ++y) {
        const Box3 b{x, y, st.LandingHeight(x, y, d.l, d.w), d.l, d.w, d.h};
        if (feasible(b)) continue;
        offers.push_back(b);
        expect.push_back(b.z + b.h > s.bin.h ? AdmitResult::kTooHigh : AdmitResult::kUnstable);
        unstable += expect.back() == AdmitResult::kUnstable;
      }
    std::vector<AdmitResult> got(offers.size());
    auto n = env.AdmitCandidates(offers.data(), static_cast<int32_t>(offers.size()),
                                 CandidateSource::kProposer, got.data());
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(*n, 0);
    for (size_t i = 0; i < offers.size(); ++i)
      EXPECT_EQ(got[i], expect[i]) << "item " << k << " offer " << i << ": " << ToString(got[i])
                                   << " vs " << ToString(expect[i]);
    EXPECT_EQ(env.candidates().n, n0);  // nothing admitted
    for (int32_t i = 0; i < n0; ++i) EXPECT_TRUE(feasible(env.candidates().placement(i)));
    ASSERT_TRUE(env.ApplyDecision(0).ok());
  }
  EXPECT_GT(unstable, 10);  // the pile offered real unstable positions
}

TEST(Admit, TheCapacityCapHolds) {
  // Cap 6 on an empty 10^3 bin: EMS gives 4 corners for each of the 6 orientations of a 2x3x1
  // item, so the scheme fills the cap (interception) and nothing more is admitted.
  {
    const Setting s = Named("pct-s2", {"capacity.max_candidates=6"});
    Environment env(s);
    env.ResetOnline(1);
    ASSERT_TRUE(env.Arrive({{2, 3, 1}}).ok());
    ASSERT_EQ(env.candidates().n, 6);
    const Box3 p{4, 4, 0, 2, 3, 1};  // feasible, not a corner
    AdmitResult r;
    EXPECT_EQ(*env.AdmitCandidates(&p, 1, CandidateSource::kProposer, &r), 0);
    EXPECT_EQ(r, AdmitResult::kFull);
    EXPECT_EQ(env.candidates().n, 6);
  }
  // Cap 10: the scheme's 4 corners of a cube, then proposer placements until the cap.
  {
    const Setting s = Named("pct-s1", {"capacity.max_candidates=10"});
    Environment env(s);
    env.ResetOnline(1);
    ASSERT_TRUE(env.Arrive({{2, 2, 2}}).ok());
    ASSERT_EQ(env.candidates().n, 4);
    std::vector<Box3> offers;
    for (int32_t x = 1; x <= 8; ++x) offers.push_back({x, 1, 0, 2, 2, 2});  // 8 new floor spots
    std::vector<AdmitResult> got(offers.size());
    auto n = env.AdmitCandidates(offers.data(), 8, CandidateSource::kProposer, got.data());
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(*n, 6);
    EXPECT_EQ(env.candidates().n, 10);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(got[i], AdmitResult::kAdmitted);
    for (int i = 6; i < 8; ++i) EXPECT_EQ(got[i], AdmitResult::kFull);
    auto r = env.Step(9);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->placement, offers[5]);
  }
}

}  // namespace
}  // namespace packtree
