// The diffusion proposer in the trainer (docs/diffusion.md): the proposals join once the gate
// opens and are chosen; the run is the same with 1 or 2 threads and a resume continues bit for
// bit (in-flight episodes are rebuilt from their placements); the checkpoint carries the
// denoiser and the gate, and plays as a policy whose chosen proposals are real placements;
// replay files of such a run store the sources and verify; the configs are validated.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/evaluate.h"
#include "model/checkpoint.h"
#include "model/network_policy.h"
#include "rollout/env_batch.h"
#include "tests/train/trainer_test_util.h"
#include "train/config.h"
#include "train/replay_io.h"
#include "train/trainer.h"

namespace packtree::train {
namespace {

using testing::Dir;
using testing::LogWithoutTimes;
using testing::RawBytes;

// The tiny run with a small proposer that joins right after the 2-update warm start.
TrainConfig ProposerConfig() {
  TrainConfig c = testing::TinyConfig();
  c.lr_decay_begin = c.lr_decay_end = 0;
  c.diffusion_samples = 6;
  c.diffusion_steps = 50;
  c.diffusion_sample_steps = 5;
  c.diffusion_width = 16;
  c.diffusion_join = 0.0;
  return c;
}

TEST(DiffusionTrainer, ProposalsJoinAndAreChosen) {
  TrainOptions o;
  o.out_dir = Dir("diffusion_join");
  std::vector<TrainProgress> seen;
  o.on_progress = [&](const TrainProgress& p) { seen.push_back(p); };
  auto r = Train(ProposerConfig(), o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(seen.size(), 6u);
  // The warm start (2 updates) keeps them out; then the gate (threshold 0) opens.
  EXPECT_FALSE(seen[0].proposals_joined);
  EXPECT_FALSE(seen[1].proposals_joined);
  EXPECT_TRUE(seen[2].proposals_joined);
  double picked = 0;
  for (const TrainProgress& p : seen) {
    EXPECT_GT(p.proposal_feasible, 0.0);
    EXPECT_LE(p.proposal_feasible, 1.0);
    EXPECT_GT(p.diffusion_loss, 0.0);
    picked += p.proposal_picked;
  }
  EXPECT_EQ(seen[0].proposal_picked, 0.0);
  EXPECT_GT(picked, 0.0);
  auto ck = model::LoadCheckpoint(r->last_checkpoint);
  ASSERT_TRUE(ck.ok()) << ck.status().message();
  EXPECT_EQ(ck->proposals_from_update, 2);
  bool has_denoiser = false;
  for (const auto& name : ck->param_names) has_denoiser |= name.rfind("denoiser.", 0) == 0;
  EXPECT_TRUE(has_denoiser);
  // The replay file stores which leaves came from the proposer, and verifies.
  ASSERT_FALSE(r->replay_file.empty());
  auto data = ReadReplay(r->replay_file);
  ASSERT_TRUE(data.ok()) << data.status().message();
  int64_t proposer_rows = 0;
  for (uint8_t source : data->cand_source)
    proposer_rows += source == static_cast<uint8_t>(CandidateSource::kProposer);
  EXPECT_GT(proposer_rows, 0);
  auto verified = VerifyReplay(*data);
  ASSERT_TRUE(verified.ok()) << verified.status().message();
  EXPECT_TRUE(verified->ok) << verified->first_mismatch;
  EXPECT_GT(verified->transitions_checked, 0);
}

TEST(DiffusionTrainer, ThreadCountAndResumeDoNotChangeTheRun) {
  TrainConfig one = ProposerConfig();
  one.threads = 1;
  TrainOptions o1;
  o1.out_dir = Dir("diffusion_t1");
  auto a = Train(one, o1);
  ASSERT_TRUE(a.ok()) << a.status().message();
  TrainOptions o2;
  o2.out_dir = Dir("diffusion_t2");
  auto b = Train(ProposerConfig(), o2);
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(LogWithoutTimes(a->log_csv), LogWithoutTimes(b->log_csv));
  auto ca = model::LoadCheckpoint(a->last_checkpoint);
  auto cb = model::LoadCheckpoint(b->last_checkpoint);
  ASSERT_TRUE(ca.ok() && cb.ok());
  EXPECT_TRUE(RawBytes(ca->params) == RawBytes(cb->params));
  EXPECT_EQ(ca->slot_actions, cb->slot_actions);

  // Stop after 4 updates (proposals joined, in-flight episodes hold proposals), resume to 6.
  TrainConfig first = ProposerConfig();
  first.steps = 8 * 8 * 4;
  TrainOptions p1;
  p1.out_dir = Dir("diffusion_part");
  auto part = Train(first, p1);
  ASSERT_TRUE(part.ok()) << part.status().message();
  TrainOptions p2;
  p2.out_dir = Dir("diffusion_part");
  p2.resume = part->last_checkpoint;
  auto rest = Train(ProposerConfig(), p2);
  ASSERT_TRUE(rest.ok()) << rest.status().message();
  EXPECT_EQ(LogWithoutTimes(rest->log_csv), LogWithoutTimes(b->log_csv));
  auto cr = model::LoadCheckpoint(rest->last_checkpoint);
  ASSERT_TRUE(cr.ok());
  EXPECT_TRUE(RawBytes(cr->params) == RawBytes(cb->params));
  EXPECT_TRUE(RawBytes(cr->adam_m) == RawBytes(cb->adam_m));
  EXPECT_EQ(cr->proposals_from_update, cb->proposals_from_update);
}

TEST(DiffusionTrainer, CheckpointPlaysWithItsProposals) {
  TrainOptions o;
  o.out_dir = Dir("diffusion_policy");
  auto r = Train(ProposerConfig(), o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Setting s = *NamedSetting("pct-s1");
  std::vector<std::string> notes;
  auto policy = model::LoadNetworkPolicy(r->last_checkpoint, s, &notes);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  Environment env(s);
  int explicit_choices = 0;
  for (int k = 0; k < 4; ++k) {
    auto ep = RunEpisode(env, **policy, *GenerateSequence(s, 1, k), 1, true);
    ASSERT_TRUE(ep.ok()) << ep.status().message();
    EXPECT_GT(ep->num_packed, 3);
    auto again = RunEpisode(env, **policy, *GenerateSequence(s, 1, k), 1, true);
    EXPECT_EQ(ep->placements, again->placements);  // sampling is seeded: the same episode
    // A chosen proposal is a placement the scheme did not offer.
    Environment check(s);
    ASSERT_TRUE(check.Reset(*GenerateSequence(s, 1, k), 1).ok());
    for (const Box3& p : ep->placements) {
      bool among = false;
      for (int32_t i = 0; i < check.candidates().n; ++i)
        among |= check.candidates().placement(i) == p;
      explicit_choices += !among;
      if (check.done()) break;
      ASSERT_TRUE(check.StepPlacement(p).ok());
      if (check.done()) break;
    }
  }
  EXPECT_GT(explicit_choices, 0);
  // A checkpoint whose gate never opened plays without proposals, and says so.
  TrainConfig closed = ProposerConfig();
  closed.diffusion_join = 2.0;  // never
  closed.steps = 8 * 8 * 2;
  TrainOptions oc;
  oc.out_dir = Dir("diffusion_closed");
  auto rc = Train(closed, oc);
  ASSERT_TRUE(rc.ok()) << rc.status().message();
  EXPECT_EQ(model::LoadCheckpoint(rc->last_checkpoint)->proposals_from_update, -1);
  notes.clear();
  ASSERT_TRUE(model::LoadNetworkPolicy(rc->last_checkpoint, s, &notes).ok());
  bool said = false;
  for (const auto& n : notes) said |= n.find("evaluated without proposals") != std::string::npos;
  EXPECT_TRUE(said);
}

// The diffusion-only arm (scheme none): every leaf is a proposal from the first update, an
// episode ends at the first item with no admitted proposal (the end shows at the next decision,
// after the step was stored: the stored step is marked done), the replay verifies, the run is the
// same with 1 or 2 threads, and a resume from a checkpoint taken with the next decision's leaves
// already admitted continues bit for bit.
TrainConfig DiffusionOnlyConfig() {
  TrainConfig c = ProposerConfig();
  c.warm_updates = 0;
  EXPECT_TRUE(c.Apply("setting.scheme=none").ok());
  return c;
}

TEST(DiffusionTrainer, DiffusionOnlyRunsVerifiesAndResumes) {
  TrainOptions o;
  o.out_dir = Dir("diffusion_only");
  std::vector<TrainProgress> seen;
  o.on_progress = [&](const TrainProgress& p) { seen.push_back(p); };
  auto r = Train(DiffusionOnlyConfig(), o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(seen.size(), 6u);
  for (const TrainProgress& p : seen) {
    EXPECT_TRUE(p.proposals_joined);
    EXPECT_EQ(p.proposal_picked, 1.0);  // there is nothing else to pick
  }
  auto ck = model::LoadCheckpoint(r->last_checkpoint);
  ASSERT_TRUE(ck.ok()) << ck.status().message();
  EXPECT_EQ(ck->proposals_from_update, 0);
  auto data = ReadReplay(r->replay_file);
  ASSERT_TRUE(data.ok()) << data.status().message();
  ASSERT_FALSE(data->cand_source.empty());
  for (uint8_t source : data->cand_source)
    ASSERT_EQ(source, static_cast<uint8_t>(CandidateSource::kProposer));
  int64_t ends = 0;
  for (uint8_t d : data->done) ends += d;
  EXPECT_GT(ends, 0);  // episodes ended through the proposals' end rule
  auto verified = VerifyReplay(*data);
  ASSERT_TRUE(verified.ok()) << verified.status().message();
  EXPECT_TRUE(verified->ok) << verified->first_mismatch;
  EXPECT_GT(verified->episodes_checked, 0);

  TrainConfig one = DiffusionOnlyConfig();
  one.threads = 1;
  TrainOptions o1;
  o1.out_dir = Dir("diffusion_only_t1");
  auto a = Train(one, o1);
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(LogWithoutTimes(a->log_csv), LogWithoutTimes(r->log_csv));
  EXPECT_TRUE(RawBytes(model::LoadCheckpoint(a->last_checkpoint)->params) == RawBytes(ck->params));

  TrainConfig first = DiffusionOnlyConfig();
  first.steps = 8 * 8 * 4;
  TrainOptions p1;
  p1.out_dir = Dir("diffusion_only_part");
  auto part = Train(first, p1);
  ASSERT_TRUE(part.ok()) << part.status().message();
  // The checkpoint holds the next decision's leaves after each slot's placements.
  auto cp = model::LoadCheckpoint(part->last_checkpoint);
  ASSERT_TRUE(cp.ok());
  int pending = 0;
  for (const auto& list : cp->slot_actions)
    for (size_t k = 0; k < list.size(); k += 6) pending += list[k] == rollout::kPendingLeaves;
  EXPECT_EQ(pending, 8);
  TrainOptions p2;
  p2.out_dir = Dir("diffusion_only_part");
  p2.resume = part->last_checkpoint;
  auto rest = Train(DiffusionOnlyConfig(), p2);
  ASSERT_TRUE(rest.ok()) << rest.status().message();
  EXPECT_EQ(LogWithoutTimes(rest->log_csv), LogWithoutTimes(r->log_csv));
  EXPECT_TRUE(RawBytes(model::LoadCheckpoint(rest->last_checkpoint)->params) ==
              RawBytes(ck->params));

  // The checkpoint plays under scheme none: every placement is a proposal, and an episode ends
  // when none is admitted.
  Setting s = *NamedSetting("pct-s1");
  ASSERT_TRUE(ApplyOverride(s, "scheme=none").ok());
  auto policy = model::LoadNetworkPolicy(r->last_checkpoint, s);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  Environment env(s);
  auto ep = RunEpisode(env, **policy, *GenerateSequence(s, 1, 0), 1, true);
  ASSERT_TRUE(ep.ok()) << ep.status().message();
  EXPECT_GT(ep->num_packed, 0);
  EXPECT_TRUE(env.done());
}

TEST(DiffusionTrainer, ConfigErrorsNameTheField) {
  TrainConfig c = ProposerConfig();
  c.diffusion_target = "best";
  EXPECT_NE(c.Validate().message().find("diffusion_target"), std::string::npos);
  c = ProposerConfig();
  c.diffusion_condition = "frozen";
  EXPECT_NE(c.Validate().message().find("diffusion_condition"), std::string::npos);
  c = ProposerConfig();
  c.diffusion_sample_steps = 51;
  EXPECT_NE(c.Validate().message().find("diffusion_sample_steps"), std::string::npos);
  c = ProposerConfig();
  c.diffusion_join = -1;
  EXPECT_NE(c.Validate().message().find("diffusion_join"), std::string::npos);
  c = DiffusionOnlyConfig();
  EXPECT_TRUE(c.Validate().ok());
  c.warm_updates = 2;  // a warm start imitates a heuristic among scheme leaves: there are none
  EXPECT_NE(c.Validate().message().find("warm_updates"), std::string::npos);
  c = DiffusionOnlyConfig();
  c.diffusion_samples = 0;
  EXPECT_NE(c.Validate().message().find("diffusion_samples"), std::string::npos);
  c = ProposerConfig();
  ASSERT_TRUE(c.Apply("diffusion_condition=joint").ok());
  ASSERT_TRUE(c.Apply("diffusion_target=taken").ok());
  EXPECT_TRUE(c.Validate().ok());
  // The keys round-trip through the config JSON.
  auto back = TrainConfig::FromJson(c.ToJson(), "test");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->diffusion_samples, 6);
  EXPECT_EQ(back->diffusion_condition, "joint");
  EXPECT_EQ(back->diffusion_target, "taken");
}

TEST(DiffusionTrainer, JointConditioningRuns) {
  TrainConfig c = ProposerConfig();
  c.diffusion_condition = "joint";
  c.diffusion_target = "taken";
  c.steps = 8 * 8 * 3;
  TrainOptions o;
  o.out_dir = Dir("diffusion_joint");
  auto r = Train(c, o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  TrainConfig d = c;
  d.diffusion_condition = "detached";
  TrainOptions od;
  od.out_dir = Dir("diffusion_detached");
  auto rd = Train(d, od);
  ASSERT_TRUE(rd.ok()) << rd.status().message();
  // The denoiser's gradient reaches the encoder in one and not the other: the runs differ.
  EXPECT_FALSE(RawBytes(model::LoadCheckpoint(r->last_checkpoint)->params) ==
               RawBytes(model::LoadCheckpoint(rd->last_checkpoint)->params));
}

// The denoiser's conditioning kept from the rollout (diffusion_hbar=rollout, the default) against
// its reference twin, a forward over each stored state in the update (recompute): with one
// minibatch per update the parameters have not moved since the rollout, so both give the same
// step; with several they part (the kept hbar is one minibatch or more older).
TEST(DiffusionTrainer, RolloutHbarMatchesItsRecomputation) {
  auto params_after = [](const std::string& hbar, int epochs, int32_t minibatch, int64_t steps,
                         const std::string& dir) {
    TrainConfig c = ProposerConfig();
    c.diffusion_hbar = hbar;
    c.epochs = epochs;
    c.minibatch = minibatch;
    c.steps = steps;
    TrainOptions o;
    o.out_dir = Dir(dir);
    auto r = Train(c, o);
    EXPECT_TRUE(r.ok()) << r.status().message();
    auto ck = model::LoadCheckpoint(r->last_checkpoint);
    EXPECT_TRUE(ck.ok()) << ck.status().message();
    return ck->params;
  };
  const std::vector<float> kept = params_after("rollout", 1, 64, 64, "hbar_kept1");
  const std::vector<float> recomputed = params_after("recompute", 1, 64, 64, "hbar_recomputed1");
  ASSERT_EQ(kept.size(), recomputed.size());
  double max_diff = 0, max_abs = 0;
  for (size_t i = 0; i < kept.size(); ++i) {
    max_diff = std::max(max_diff, static_cast<double>(std::fabs(kept[i] - recomputed[i])));
    max_abs = std::max(max_abs, static_cast<double>(std::fabs(recomputed[i])));
  }
  // The same hbar up to the kernels' rounding on other batch shapes (16-state decision slices
  // against the update's rows).
  EXPECT_LE(max_diff, 1e-5 * std::max(1.0, max_abs));
  // Three updates of two epochs: later minibatches see moved parameters, so the runs differ.
  EXPECT_FALSE(RawBytes(params_after("rollout", 2, 16, 64 * 3, "hbar_kept3")) ==
               RawBytes(params_after("recompute", 2, 16, 64 * 3, "hbar_recomputed3")));
  TrainConfig bad = ProposerConfig();
  bad.diffusion_hbar = "cached";
  EXPECT_NE(bad.Validate().message().find("diffusion_hbar"), std::string::npos);
}

}  // namespace
}  // namespace packtree::train
