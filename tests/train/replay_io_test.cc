// Replay files: exact round trip of every column, pool offsets rebased across Clear(),
// byte-identical files for the same run whatever the thread count, re-simulation (verify) of
// random-policy episodes with the first mismatch reported precisely, and errors for bad files.
#include "train/replay_io.h"

#include <gtest/gtest.h>
#include <hdf5.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

#include "model/checkpoint.h"
#include "rollout/batch_policy.h"
#include "rollout/env_batch.h"
#include "tests/train/replay_fixture.h"

namespace packtree::train {
namespace {

using model::Checkpoint;
using model::LoadCheckpoint;
using model::SaveCheckpoint;

using testing::FillWithRandomPolicy;
using testing::RandomRun;
using testing::RandomRunOptions;
using testing::ReadBytes;
using testing::TempDir;

// Transition t of the file equals transition u of the buffer, boxes and candidates included.
void ExpectSameTransition(const ReplayData& d, int64_t t, const ReplayBuffer& b, int64_t u) {
  ASSERT_EQ(d.episode_id[t], b.episode_id()[u]);
  ASSERT_EQ(d.step[t], b.step()[u]);
  ASSERT_EQ(d.action[t], b.action()[u]);
  ASSERT_EQ(d.heuristic_action[t], b.heuristic_action()[u]);
  ASSERT_EQ(d.reward[t], b.reward()[u]);
  ASSERT_EQ(d.done[t], b.done()[u]);
  ASSERT_EQ(d.value[t], b.value()[u]);
  ASSERT_EQ(d.log_prob[t], b.log_prob()[u]);
  ASSERT_EQ(d.placement[t], b.placement()[u]);
  ASSERT_EQ(d.item[t], b.item()[u]);
  ASSERT_EQ(d.num_boxes[t], b.num_boxes()[u]);
  ASSERT_EQ(d.num_candidates[t], b.num_candidates()[u]);
  const model::StateView v = b.View(u);
  for (int32_t i = 0; i < v.num_boxes; ++i) {
    const int64_t r = d.box_begin[t] + i;
    ASSERT_EQ(d.box(r),
              (Box3{v.box_x[i], v.box_y[i], v.box_z[i], v.box_l[i], v.box_w[i], v.box_h[i]}));
    ASSERT_EQ(d.box_density[r], v.box_density[i]);
  }
  for (int32_t i = 0; i < v.num_candidates; ++i) {
    const int64_t r = d.cand_begin[t] + i;
    ASSERT_EQ(d.candidate(r),
              (Box3{v.cand_x[i], v.cand_y[i], v.cand_z[i], v.cand_l[i], v.cand_w[i], v.cand_h[i]}));
    ASSERT_EQ(d.cand_orientation[r], v.cand_orientation[i]);
    ASSERT_EQ(d.cand_support[r], v.cand_support[i]);
    ASSERT_EQ(d.cand_gap[r], v.cand_gap[i]);
  }
}

// Two raw states hold the same rows, every column compared.
void ExpectSameState(const model::StateView& x, const model::StateView& y) {
  ASSERT_EQ(x.num_boxes, y.num_boxes);
  ASSERT_EQ(x.num_candidates, y.num_candidates);
  EXPECT_EQ(x.item, y.item);
  for (int32_t i = 0; i < x.num_boxes; ++i) {
    ASSERT_EQ((Box3{x.box_x[i], x.box_y[i], x.box_z[i], x.box_l[i], x.box_w[i], x.box_h[i]}),
              (Box3{y.box_x[i], y.box_y[i], y.box_z[i], y.box_l[i], y.box_w[i], y.box_h[i]}));
    ASSERT_EQ(x.box_density[i], y.box_density[i]);
  }
  for (int32_t i = 0; i < x.num_candidates; ++i) {
    ASSERT_EQ((Box3{x.cand_x[i], x.cand_y[i], x.cand_z[i], x.cand_l[i], x.cand_w[i], x.cand_h[i]}),
              (Box3{y.cand_x[i], y.cand_y[i], y.cand_z[i], y.cand_l[i], y.cand_w[i], y.cand_h[i]}));
    ASSERT_EQ(x.cand_orientation[i], y.cand_orientation[i]);
    ASSERT_EQ(x.cand_support[i], y.cand_support[i]);
    ASSERT_EQ(x.cand_gap[i], y.cand_gap[i]);
  }
}

StatusOr<RandomRun> SmallRun(bool parallel = false) {
  RandomRunOptions o;
  o.setting = "pct-s1";
  o.batch = 8;
  o.steps = 80;
  o.parallel = parallel;
  return FillWithRandomPolicy(o);
}

Status WriteRun(const RandomRun& run, const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(auto writer,
                            ReplayWriter::Open(path, run.config_json, run.setting.bin));
  PACKTREE_RETURN_IF_ERROR(writer->Append(*run.buffer));
  PACKTREE_RETURN_IF_ERROR(writer->Flush());
  return writer->Close();
}

TEST(ReplayIo, RoundTripIsExact) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok()) << run.status().message();
  const ReplayBuffer& b = *run->buffer;
  ASSERT_GT(b.episodes().size(), 3u);
  const std::string path = TempDir("replay_roundtrip") + "/replay.h5";
  ASSERT_TRUE(WriteRun(*run, path).ok());
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->schema_version, kReplaySchemaVersion);
  EXPECT_EQ(d->config_json, run->config_json);
  EXPECT_EQ(d->bin, run->setting.bin);
  EXPECT_EQ(d->commits, 2);  // the Flush and the Close
  ASSERT_EQ(d->size(), b.size());
  EXPECT_EQ(static_cast<int64_t>(d->box_x.size()), b.box_rows());
  EXPECT_EQ(static_cast<int64_t>(d->cand_x.size()), b.cand_rows());
  for (int64_t t = 0; t < b.size(); ++t) ExpectSameTransition(*d, t, b, t);
  ASSERT_EQ(d->episodes.size(), b.episodes().size());
  for (size_t i = 0; i < b.episodes().size(); ++i) {
    EXPECT_EQ(d->episodes[i].episode_id, b.episodes()[i].episode_id);
    EXPECT_EQ(d->episodes[i].seed, b.episodes()[i].seed);
    EXPECT_EQ(d->episodes[i].utilization, b.episodes()[i].utilization);
    EXPECT_EQ(d->episodes[i].num_packed, b.episodes()[i].num_packed);
    EXPECT_EQ(d->episodes[i].episode_return, b.episodes()[i].episode_return);
  }
}

// The trainer's pattern: collect, Append, Clear, collect again. Pool offsets continue.
TEST(ReplayIo, AppendsAcrossClearAndIncrementalSlicesAreRebased) {
  RandomRunOptions o;
  o.batch = 8;
  o.steps = 60;
  const std::string path = TempDir("replay_clear") + "/replay.h5";
  std::unique_ptr<ReplayWriter> writer;
  // Reference: the same run without clearing.
  StatusOr<RandomRun> reference = FillWithRandomPolicy(o);
  ASSERT_TRUE(reference.ok());
  int64_t appended_upto = 0, episodes_upto = 0;
  StatusOr<RandomRun> run = FillWithRandomPolicy(o, [&](int32_t k, RandomRun& r) -> Status {
    if (k == 0) {
      PACKTREE_ASSIGN_OR_RETURN(writer, ReplayWriter::Open(path, r.config_json, r.setting.bin));
    }
    ReplayWriter& w = *writer;
    if (k % 7 == 6) {  // incremental slice without clearing
      PACKTREE_RETURN_IF_ERROR(w.Append(*r.buffer, appended_upto, episodes_upto));
      appended_upto = r.buffer->size();
      episodes_upto = static_cast<int64_t>(r.buffer->episodes().size());
      PACKTREE_RETURN_IF_ERROR(w.Flush());
    }
    if (k % 20 == 19) {  // persist the rest and clear, as between PPO iterations
      PACKTREE_RETURN_IF_ERROR(w.Append(*r.buffer, appended_upto, episodes_upto));
      r.buffer->Clear();
      appended_upto = episodes_upto = 0;
    }
    return Status::Ok();
  });
  ASSERT_TRUE(run.ok()) << run.status().message();
  ASSERT_TRUE(writer->Append(*run->buffer, appended_upto, episodes_upto).ok());
  ASSERT_TRUE(writer->Close().ok());
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok()) << d.status().message();
  const ReplayBuffer& ref = *reference->buffer;
  ASSERT_EQ(d->size(), ref.size());
  for (int64_t t = 0; t < ref.size(); ++t) ExpectSameTransition(*d, t, ref, t);
  EXPECT_EQ(d->episodes.size(), ref.episodes().size());
  EXPECT_EQ(static_cast<int64_t>(d->box_x.size()), ref.box_rows());
}

// The file holds enough to rebuild the network input: WriteStateRows over ReplayData::View gives
// the same observation rows as ReplayBuffer::Gather over the buffer, bit for bit.
TEST(ReplayIo, FileRebuildsTheSameNetworkInputAsTheBuffer) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  const std::string path = TempDir("replay_gather") + "/replay.h5";
  ASSERT_TRUE(WriteRun(*run, path).ok());
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok());
  const ReplayBuffer& b = *run->buffer;
  const Setting& s = run->setting;
  std::vector<int64_t> idx;
  for (int64_t t = 0; t < b.size(); t += 7) idx.push_back(t);
  const int32_t n = static_cast<int32_t>(idx.size());
  model::BatchObservation from_buffer, from_file;
  model::AllocateObservation(n, s.capacity.max_items, s.capacity.max_candidates, &from_buffer);
  model::AllocateObservation(n, s.capacity.max_items, s.capacity.max_candidates, &from_file);
  b.Gather(idx.data(), n, &from_buffer);
  std::vector<int32_t> nb(n), nc(n);
  for (int32_t i = 0; i < n; ++i) {
    nb[i] = d->num_boxes[idx[i]];
    nc[i] = d->num_candidates[idx[i]];
  }
  model::LayoutObservation(n, nb.data(), nc.data(), &from_file);
  for (int32_t i = 0; i < n; ++i) model::WriteStateRows(d->bin, i, d->View(idx[i]), &from_file);
  EXPECT_EQ(from_file.num_nodes, from_buffer.num_nodes);
  EXPECT_GT(from_file.num_boxes, 0);
  EXPECT_EQ(from_file.node_offsets, from_buffer.node_offsets);
  EXPECT_EQ(from_file.box_features, from_buffer.box_features);
  EXPECT_EQ(from_file.cand_features, from_buffer.cand_features);
  EXPECT_EQ(from_file.item_features, from_buffer.item_features);
  EXPECT_EQ(from_file.positions, from_buffer.positions);
}

void ExpectSameObservation(const model::BatchObservation& a, const model::BatchObservation& b) {
  EXPECT_EQ(a.num_states, b.num_states);
  EXPECT_EQ(a.num_nodes, b.num_nodes);
  EXPECT_EQ(a.num_boxes, b.num_boxes);
  EXPECT_EQ(a.num_candidates, b.num_candidates);
  EXPECT_EQ(a.node_offsets, b.node_offsets);
  EXPECT_EQ(a.box_offsets, b.box_offsets);
  EXPECT_EQ(a.cand_offsets, b.cand_offsets);
  EXPECT_EQ(a.box_features, b.box_features);
  EXPECT_EQ(a.box_node, b.box_node);
  EXPECT_EQ(a.cand_features, b.cand_features);
  EXPECT_EQ(a.cand_node, b.cand_node);
  EXPECT_EQ(a.item_features, b.item_features);
  EXPECT_EQ(a.item_node, b.item_node);
  EXPECT_EQ(a.positions, b.positions);
}

// Gather (offsets straight into the output, states split over oneTBB threads from 64 states on)
// writes the same bytes as the simple serial GatherReference, on 1 thread and on several, for
// seeded minibatches, a minibatch with repeated transitions, a short one (serial) and none.
TEST(ReplayBuffer, GatherMatchesTheReferencePathWhateverTheThreads) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  const ReplayBuffer& b = *run->buffer;
  const Setting& s = run->setting;
  Rng rng(5);
  std::vector<std::vector<int64_t>> sets = b.ShuffledMinibatches(200, rng);
  sets.resize(2);
  sets.push_back({3, 3, 17, 3, 0, b.size() - 1});
  sets.back().resize(150, 42);  // repeats, parallel path
  sets.push_back({9, 1, 5});
  sets.push_back({});
  for (const auto& idx : sets) {
    const int32_t n = static_cast<int32_t>(idx.size());
    model::BatchObservation ref, one, many;
    for (auto* o : {&ref, &one, &many})
      model::AllocateObservation(std::max(n, 1), s.capacity.max_items, s.capacity.max_candidates,
                                 o);
    b.GatherReference(idx.data(), n, &ref);
    {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
      b.Gather(idx.data(), n, &one);
    }
    {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, 4);
      b.Gather(idx.data(), n, &many);
    }
    SCOPED_TRACE("minibatch of " + std::to_string(n));
    ExpectSameObservation(one, ref);
    ExpectSameObservation(many, ref);
  }
}

// The same seed gives the same minibatches (a permutation of all transitions).
TEST(ReplayBuffer, ShuffledMinibatchesAreSeeded) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  Rng a(9), b(9), c(10);
  const auto x = run->buffer->ShuffledMinibatches(64, a);
  EXPECT_EQ(x, run->buffer->ShuffledMinibatches(64, b));
  EXPECT_NE(x, run->buffer->ShuffledMinibatches(64, c));
  std::vector<int64_t> all;
  for (const auto& m : x) all.insert(all.end(), m.begin(), m.end());
  std::sort(all.begin(), all.end());
  ASSERT_EQ(static_cast<int64_t>(all.size()), run->buffer->size());
  for (int64_t i = 0; i < run->buffer->size(); ++i) ASSERT_EQ(all[i], i);
}

// Two buffers hold the same transitions, every column and every row compared.
void ExpectSameBuffer(const ReplayBuffer& x, const ReplayBuffer& y) {
  ASSERT_EQ(x.size(), y.size());
  ASSERT_EQ(x.box_rows(), y.box_rows());
  ASSERT_EQ(x.cand_rows(), y.cand_rows());
  EXPECT_EQ(x.episode_id(), y.episode_id());
  EXPECT_EQ(x.step(), y.step());
  EXPECT_EQ(x.action(), y.action());
  EXPECT_EQ(x.heuristic_action(), y.heuristic_action());
  EXPECT_EQ(x.reward(), y.reward());
  EXPECT_EQ(x.done(), y.done());
  EXPECT_EQ(x.value(), y.value());
  EXPECT_EQ(x.log_prob(), y.log_prob());
  EXPECT_EQ(x.placement(), y.placement());
  EXPECT_EQ(x.item(), y.item());
  EXPECT_EQ(x.num_boxes(), y.num_boxes());
  EXPECT_EQ(x.num_candidates(), y.num_candidates());
  EXPECT_EQ(x.box_begin(), y.box_begin());
  EXPECT_EQ(x.cand_begin(), y.cand_begin());
  for (int64_t t = 0; t < x.size(); ++t) {
    SCOPED_TRACE("transition " + std::to_string(t));
    ExpectSameState(x.View(t), y.View(t));
  }
}

// AppendFromBatch takes the row offsets from the batch's observation layout when the batch
// writes observations, and counts them itself otherwise; AppendAndStep copies the slots inside
// the step. All three give the same buffer, and the stored blocks are the environments' states.
TEST(ReplayBuffer, AppendWithAndWithoutTheObservationLayoutAndFusedAgree) {
  const Setting s = *NamedSetting("pct-s1");
  // More slots than two of the parallel chunks (64), so that oneTBB workers, not only the
  // calling thread, copy slots.
  const int32_t batch = 1024, steps = 6;
  ReplayCapacity cap;
  cap.transitions = int64_t{batch} * steps;
  cap.boxes = cap.transitions * s.capacity.max_items;
  cap.candidates = cap.transitions * s.capacity.max_candidates;
  ReplayBuffer with(s.bin, cap), without(s.bin, cap), fused(s.bin, cap);
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 4;
  o.grain = 4;
  rollout::EnvBatch a(s, o), d(s, o);
  o.write_observations = false;
  rollout::EnvBatch c(s, o);
  rollout::RandomBatchPolicy policy(4);
  ASSERT_TRUE(a.Reset().ok() && c.Reset().ok() && d.Reset().ok());
  std::vector<int32_t> actions(batch), h(batch);
  std::vector<float> v(batch), lp(batch);
  for (int32_t k = 0; k < steps; ++k) {
    ASSERT_TRUE(policy.Act(a, actions.data()).ok());
    for (int32_t i = 0; i < batch; ++i) {
      v[i] = 0.25f * i + k;
      lp[i] = -0.5f * i;
      h[i] = k % 3 == 0 ? -1 : 0;
    }
    StatusOr<int64_t> fa = with.AppendFromBatch(a, actions.data(), v.data(), lp.data(), h.data());
    StatusOr<int64_t> fc =
        without.AppendFromBatch(c, actions.data(), v.data(), lp.data(), h.data());
    ASSERT_TRUE(fa.ok() && fc.ok());
    ASSERT_EQ(*fa, *fc);
    // The stored block is the environment's state at the time of the append, column by column.
    for (int32_t i = 0; i < batch; ++i) {
      SCOPED_TRACE("step " + std::to_string(k) + " slot " + std::to_string(i));
      ExpectSameState(with.View(*fa + i), model::View(a.env(i)));
    }
    ASSERT_TRUE(a.Step(actions.data()).ok() && c.Step(actions.data()).ok());
    with.SetOutcomes(*fa, batch, a.rewards(), a.dones());
    without.SetOutcomes(*fc, batch, c.rewards(), c.dones());
    StatusOr<int64_t> fd = fused.AppendAndStep(d, actions.data(), v.data(), lp.data(), h.data());
    ASSERT_TRUE(fd.ok()) << fd.status().message();
    ASSERT_EQ(*fd, *fa);
    for (int32_t i = 0; i < batch; ++i) ASSERT_EQ(d.rewards()[i], a.rewards()[i]);
  }
  EXPECT_GT(with.box_rows(), 0);
  ExpectSameBuffer(with, without);
  ExpectSameBuffer(with, fused);
}

// A failed fused step keeps nothing of that step: the buffer is as before it.
TEST(ReplayBuffer, AFailedFusedStepLeavesTheBufferAsItWas) {
  const Setting s = *NamedSetting("pct-s1");
  const int32_t batch = 4;
  ReplayBuffer buf(s.bin,
                   ReplayCapacity{16, 16 * s.capacity.max_items, 16 * s.capacity.max_candidates});
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  rollout::EnvBatch env(s, o);
  ASSERT_TRUE(env.Reset().ok());
  std::vector<int32_t> actions(batch, 0);
  ASSERT_TRUE(buf.AppendAndStep(env, actions.data(), nullptr, nullptr, nullptr).ok());
  ASSERT_EQ(buf.size(), batch);
  const int64_t boxes = buf.box_rows(), cands = buf.cand_rows();
  actions[2] = env.env(2).candidates().n;  // out of range: slot 2's step fails
  StatusOr<int64_t> r = buf.AppendAndStep(env, actions.data(), nullptr, nullptr, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("slot 2"), std::string::npos) << r.status().message();
  EXPECT_EQ(buf.size(), batch);
  EXPECT_EQ(buf.box_rows(), boxes);
  EXPECT_EQ(buf.cand_rows(), cands);
}

// A buffer too small for the next batch step refuses it with kCapacityExceeded and keeps what it
// holds: by transitions, by box rows and by candidate rows.
TEST(ReplayBuffer, AppendBeyondCapacityIsAnErrorAndChangesNothing) {
  const Setting s = *NamedSetting("pct-s1");
  const int32_t batch = 6;
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 2;
  rollout::EnvBatch env(s, o);
  rollout::RandomBatchPolicy policy(2);
  ASSERT_TRUE(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  // Two steps so that the second holds placed boxes.
  ASSERT_TRUE(policy.Act(env, actions.data()).ok());
  ASSERT_TRUE(env.Step(actions.data()).ok());
  ASSERT_TRUE(policy.Act(env, actions.data()).ok());
  int64_t boxes = 0, cands = 0;
  for (int32_t i = 0; i < batch; ++i) {
    boxes += env.env(i).num_packed();
    cands += env.env(i).candidates().n;
  }
  ASSERT_GT(boxes, 0);
  for (int which = 0; which < 3; ++which) {
    ReplayCapacity cap{batch, boxes, cands};
    if (which == 0) cap.transitions = batch - 1;
    if (which == 1) cap.boxes = boxes - 1;
    if (which == 2) cap.candidates = cands - 1;
    ReplayBuffer buf(s.bin, cap);
    StatusOr<int64_t> r = buf.AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
    SCOPED_TRACE("capacity case " + std::to_string(which));
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kCapacityExceeded);
    EXPECT_EQ(buf.size(), 0);
    EXPECT_EQ(buf.box_rows(), 0);
    EXPECT_EQ(buf.cand_rows(), 0);
  }
  ReplayBuffer exact(s.bin, ReplayCapacity{batch, boxes, cands});
  StatusOr<int64_t> r = exact.AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
  ASSERT_TRUE(r.ok()) << r.status().message();
  for (int32_t i = 0; i < batch; ++i) ExpectSameState(exact.View(*r + i), model::View(env.env(i)));
}

TEST(ReplayIo, SameRunGivesByteIdenticalFilesWhateverTheThreads) {
  const std::string dir = TempDir("replay_bytes");
  StatusOr<RandomRun> serial = SmallRun(false), parallel = SmallRun(true);
  ASSERT_TRUE(serial.ok() && parallel.ok());
  ASSERT_TRUE(WriteRun(*serial, dir + "/a.h5").ok());
  ASSERT_TRUE(WriteRun(*parallel, dir + "/b.h5").ok());
  const std::string a = ReadBytes(dir + "/a.h5"), b = ReadBytes(dir + "/b.h5");
  ASSERT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == b) << "sizes " << a.size() << " and " << b.size();
}

TEST(ReplayIo, VerifyAcceptsAFaithfulFile) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  const std::string path = TempDir("replay_verify") + "/replay.h5";
  ASSERT_TRUE(WriteRun(*run, path).ok());
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok());
  StatusOr<ReplayVerification> v = VerifyReplay(*d);
  ASSERT_TRUE(v.ok()) << v.status().message();
  EXPECT_TRUE(v->ok) << v->first_mismatch;
  EXPECT_EQ(v->transitions_checked, d->size());  // the config has the seed: partial ones too
  EXPECT_EQ(v->episodes_checked, static_cast<int64_t>(d->episodes.size()));
  // The episodes still running at the end: those with transitions but no finished record (at
  // most one per slot; a slot whose episode ended on the last step has none).
  std::set<int64_t> running(d->episode_id.begin(), d->episode_id.end());
  for (const auto& e : d->episodes) running.erase(e.episode_id);
  ASSERT_GT(running.size(), 0u);  // the check below covers rebuilding partial episodes
  ASSERT_LE(running.size(), 8u);
  const int64_t num_running = static_cast<int64_t>(running.size());
  EXPECT_EQ(v->partial_episodes, num_running);
  EXPECT_EQ(v->skipped_episodes, 0);
  // Without the run seed in the config, running episodes cannot be rebuilt: counted, not checked.
  ReplayData no_seed = *d;
  no_seed.config_json = R"({"setting":"pct-s1"})";
  v = VerifyReplay(no_seed);
  ASSERT_TRUE(v.ok()) << v.status().message();
  EXPECT_TRUE(v->ok);
  EXPECT_EQ(v->skipped_episodes, num_running);
  EXPECT_EQ(v->partial_episodes, 0);
  EXPECT_EQ(v->episodes_checked, static_cast<int64_t>(d->episodes.size()));
  EXPECT_LT(v->transitions_checked, d->size());
}

// Index of the k-th step (k >= 1) of the first recorded episode with more than k steps.
int64_t FindStep(const ReplayData& d, int32_t k, int64_t* episode) {
  for (const auto& r : d.episodes)
    if (r.num_packed > k)
      for (int64_t t = 0; t < d.size(); ++t)
        if (d.episode_id[t] == r.episode_id && d.step[t] == k) {
          *episode = r.episode_id;
          return t;
        }
  return -1;
}

TEST(ReplayIo, VerifyReportsTheFirstMismatchPrecisely) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  const std::string path = TempDir("replay_mismatch") + "/replay.h5";
  ASSERT_TRUE(WriteRun(*run, path).ok());
  const ReplayData good = *ReadReplay(path);
  int64_t e = -1;
  const int64_t t = FindStep(good, 3, &e);
  ASSERT_GE(t, 0);
  {  // a stored placement that is not the chosen candidate
    ReplayData d = good;
    d.placement[t].z += 1;
    StatusOr<ReplayVerification> v = VerifyReplay(d);
    ASSERT_TRUE(v.ok());
    EXPECT_FALSE(v->ok);
    const Box3 p = good.placement[t];
    char expected[200];
    std::snprintf(expected, sizeof expected,
                  "episode %lld step 3: placement mismatch: expected (x=%d y=%d z=%d l=%d w=%d "
                  "h=%d) (stored), action %d selects (x=%d y=%d z=%d l=%d w=%d h=%d)",
                  static_cast<long long>(e), p.x, p.y, p.z + 1, p.l, p.w, p.h, good.action[t], p.x,
                  p.y, p.z, p.l, p.w, p.h);
    EXPECT_EQ(v->first_mismatch, expected);
  }
  {  // a different action changes the next state: caught at the placement or at step 4
    ReplayData d = good;
    d.action[t] = (d.action[t] + 1) % d.num_candidates[t];
    if (d.num_candidates[t] > 1) {
      StatusOr<ReplayVerification> v = VerifyReplay(d);
      ASSERT_TRUE(v.ok());
      EXPECT_FALSE(v->ok);
      EXPECT_EQ(v->first_mismatch.find("episode " + std::to_string(e) + " step 3: "), 0u)
          << v->first_mismatch;
    }
  }
  {  // a wrong final utilization in the record
    ReplayData d = good;
    d.episodes[0].utilization += 1e-9;
    StatusOr<ReplayVerification> v = VerifyReplay(d);
    ASSERT_TRUE(v.ok());
    EXPECT_FALSE(v->ok);
    EXPECT_EQ(v->first_mismatch.find("episode " + std::to_string(d.episodes[0].episode_id) +
                                     ": final utilization mismatch: record "),
              0u)
        << v->first_mismatch;
  }
  {  // a stored fit descriptor that the candidate generator does not reproduce
    ReplayData d = good;
    d.cand_gap[d.cand_begin[t] + 1] += 0.5f;
    StatusOr<ReplayVerification> v = VerifyReplay(d);
    ASSERT_TRUE(v.ok());
    EXPECT_EQ(v->first_mismatch.find("episode " + std::to_string(e) +
                                     " step 3: candidate 1: stored support "),
              0u)
        << v->first_mismatch;
  }
  {  // a missing step
    ReplayData d = good;
    d.step[t] = 99;
    StatusOr<ReplayVerification> v = VerifyReplay(d);
    ASSERT_TRUE(v.ok());
    EXPECT_EQ(v->first_mismatch, "episode " + std::to_string(e) +
                                     " step 3: stored steps are not 0, 1, 2, ... (found "
                                     "step 4)");
  }
}

TEST(ReplayIo, SettingFromConfigJsonAppliesOverrides) {
  StatusOr<Setting> s = SettingFromConfigJson(
      R"({"setting":"pct-s1","overrides":["orientations=6","stability=none"]})");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->orientation_count, 6);
  EXPECT_EQ(s->stability, StabilityRule::kNone);
  EXPECT_FALSE(SettingFromConfigJson("{").ok());
  EXPECT_FALSE(SettingFromConfigJson(R"({"overrides":[]})").ok());
  EXPECT_FALSE(SettingFromConfigJson(R"({"setting":"pct-s1","overrides":[3]})").ok());
  EXPECT_FALSE(SettingFromConfigJson(R"({"setting":"no-such-setting"})").ok());
}

TEST(ReplayIo, BadFilesGiveOneClearLine) {
  const std::string dir = TempDir("replay_bad");
  StatusOr<ReplayData> r = ReadReplay(dir + "/missing.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "replay " + dir + "/missing.h5: no such file");

  std::ofstream(dir + "/text.h5") << "not hdf5\n";
  r = ReadReplay(dir + "/text.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(),
            "replay " + dir + "/text.h5: not a readable HDF5 file (truncated or corrupt)");

  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  ASSERT_TRUE(WriteRun(*run, dir + "/good.h5").ok());
  const std::string bytes = ReadBytes(dir + "/good.h5");
  std::ofstream(dir + "/half.h5", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  r = ReadReplay(dir + "/half.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(r.status().message().find("replay " + dir + "/half.h5: "), 0u);
  EXPECT_EQ(r.status().message().find('\n'), std::string::npos);

  {  // a future schema version
    hid_t f = H5Fopen((dir + "/good.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
    const int32_t v = kReplaySchemaVersion + 1;
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_INT32, &v), 0);
    H5Aclose(a);
    H5Fclose(f);
  }
  r = ReadReplay(dir + "/good.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "replay " + dir + "/good.h5: schema version " +
                                      std::to_string(kReplaySchemaVersion + 1) +
                                      ", this build reads versions 1 to " +
                                      std::to_string(kReplaySchemaVersion));

  {  // an HDF5 file that is not a replay
    hid_t f = H5Fcreate((dir + "/other.h5").c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    H5Fclose(f);
  }
  r = ReadReplay(dir + "/other.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "replay " + dir +
                                      "/other.h5: not a packtree replay file (attribute format "
                                      "is not 'packtree-replay')");
}

TEST(ReplayIo, WriterErrorsAreStatuses) {
  StatusOr<std::unique_ptr<ReplayWriter>> w =
      ReplayWriter::Open("/nonexistent/dir/replay.h5", "{}", Size3{10, 10, 10});
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.status().message(), "replay /nonexistent/dir/replay.h5: cannot create the file");

  const std::string path = TempDir("replay_closed") + "/replay.h5";
  w = ReplayWriter::Open(path, "{}", Size3{10, 10, 10});
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE((*w)->Close().ok());
  ReplayBuffer empty(Size3{10, 10, 10}, ReplayCapacity{});
  Status st = (*w)->Append(empty);
  EXPECT_EQ(st.code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(st.message(), "replay " + path + ": writer is closed");
  EXPECT_EQ((*w)->stats().commits, 1);
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->size(), 0);
}

// The demo files for `packtree replay inspect|verify|render` until `packtree train` writes them:
// a random-policy run on pct-s1 (B = 16, 64 batch steps) and a small checkpoint, written to
// $PACKTREE_BINARY_DIR/replay_demo/ (docs/replay_format.md).
TEST(ReplayDemo, WritesAReplayAndACheckpointTheCliReads) {
  const char* binary_dir = std::getenv("PACKTREE_BINARY_DIR");
  const std::string dir =
      (binary_dir ? std::string(binary_dir) : TempDir("replay_demo")) + "/replay_demo";
  std::filesystem::create_directories(dir);
  RandomRunOptions o;
  o.batch = 16;
  o.steps = 64;
  StatusOr<RandomRun> run = FillWithRandomPolicy(o);
  ASSERT_TRUE(run.ok()) << run.status().message();
  ASSERT_TRUE(WriteRun(*run, dir + "/replay.h5").ok());
  Checkpoint c;
  c.config_json = run->config_json;
  c.param_names = {"demo.w", "demo.b"};
  c.param_rows = {8, 1};
  c.param_cols = {4, 4};
  for (int i = 0; i < 36; ++i) c.params.push_back(0.01f * static_cast<float>(i));
  c.env_steps = run->buffer->size();
  c.episodes = static_cast<int64_t>(run->buffer->episodes().size());
  ASSERT_TRUE(SaveCheckpoint(dir + "/checkpoint.h5", c).ok());
  StatusOr<ReplayData> d = ReadReplay(dir + "/replay.h5");
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->size(), 16 * 64);
  StatusOr<ReplayVerification> v = VerifyReplay(*d);
  ASSERT_TRUE(v.ok() && v->ok);
  EXPECT_TRUE(
      LoadCheckpoint(dir + "/checkpoint.h5", c.param_names, c.param_rows, c.param_cols).ok());
}

// Proposer candidates (source 1) are stored with their source, read back, and re-admitted by
// VerifyReplay; a changed source or an inadmissible stored proposal is a mismatch.
TEST(ReplayIo, ProposerCandidatesRoundTripAndVerify) {
  RandomRunOptions o;
  o.setting = "pct-s1";
  o.batch = 4;
  o.steps = 40;
  o.offer_proposals = true;
  StatusOr<RandomRun> run = FillWithRandomPolicy(o);
  ASSERT_TRUE(run.ok()) << run.status().message();
  const std::string dir = TempDir("replay_proposals");
  ASSERT_TRUE(WriteRun(*run, dir + "/replay.h5").ok());
  StatusOr<ReplayData> d = ReadReplay(dir + "/replay.h5");
  ASSERT_TRUE(d.ok()) << d.status().message();
  ASSERT_EQ(d->cand_source.size(), d->cand_x.size());
  int64_t proposals = 0, chosen = 0;
  for (int64_t t = 0; t < d->size(); ++t) {
    const model::StateView v = run->buffer->View(t);
    for (int32_t i = 0; i < v.num_candidates; ++i) {
      ASSERT_EQ(d->cand_source[d->cand_begin[t] + i], v.cand_source[i]) << t << " " << i;
      proposals += v.cand_source[i] == static_cast<uint8_t>(CandidateSource::kProposer);
    }
    chosen += v.cand_source[d->action[t]] == static_cast<uint8_t>(CandidateSource::kProposer);
  }
  EXPECT_GT(proposals, d->size() / 2);  // most states had a feasible non-candidate to offer
  EXPECT_GT(chosen, 0);                 // and the random policy took some of them
  StatusOr<ReplayVerification> v = VerifyReplay(*d);
  ASSERT_TRUE(v.ok()) << v.status().message();
  EXPECT_TRUE(v->ok) << v->first_mismatch;
  EXPECT_EQ(v->transitions_checked, d->size());

  // A proposer row relabelled as a scheme row: the re-simulation has no such scheme candidate.
  ReplayData relabelled = *d;
  int64_t row = -1;
  for (int64_t i = 0; i < static_cast<int64_t>(relabelled.cand_source.size()) && row < 0; ++i)
    if (relabelled.cand_source[i] == 1) row = i;
  ASSERT_GE(row, 0);
  relabelled.cand_source[row] = 0;
  v = VerifyReplay(relabelled);
  ASSERT_TRUE(v.ok());
  EXPECT_FALSE(v->ok);
  EXPECT_NE(v->first_mismatch.find("candidates, re-simulation has"), std::string::npos)
      << v->first_mismatch;
  // A stored proposal that floats: not admitted, named in the mismatch.
  ReplayData floating = *d;
  floating.cand_z[row] += 1;
  v = VerifyReplay(floating);
  ASSERT_TRUE(v.ok());
  EXPECT_FALSE(v->ok);
  EXPECT_NE(v->first_mismatch.find("is not admitted (not at the landing height)"),
            std::string::npos)
      << v->first_mismatch;
}

// A schema version 1 file (no /candidates/source) reads as all-scheme candidates and verifies.
TEST(ReplayIo, VersionOneFilesReadAsSchemeCandidates) {
  StatusOr<RandomRun> run = SmallRun();
  ASSERT_TRUE(run.ok());
  const std::string path = TempDir("replay_v1") + "/replay.h5";
  ASSERT_TRUE(WriteRun(*run, path).ok());
  {  // make it a version 1 file: the version attribute, and no source dataset
    hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
    const int32_t one = 1;
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_INT32, &one), 0);
    H5Aclose(a);
    ASSERT_GE(H5Ldelete(f, "/candidates/source", H5P_DEFAULT), 0);
    H5Fclose(f);
  }
  StatusOr<ReplayData> d = ReadReplay(path);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->schema_version, 1);
  ASSERT_EQ(d->cand_source.size(), d->cand_x.size());
  EXPECT_TRUE(
      std::all_of(d->cand_source.begin(), d->cand_source.end(), [](uint8_t s) { return s == 0; }));
  StatusOr<ReplayVerification> v = VerifyReplay(*d);
  ASSERT_TRUE(v.ok()) << v.status().message();
  EXPECT_TRUE(v->ok) << v->first_mismatch;
}

}  // namespace
}  // namespace packtree::train
