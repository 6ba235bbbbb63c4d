// Replay buffer speed (docs/benchmarks.md, "Replay buffer and checkpoints"):
//   - minibatch sampling from RAM: ShuffledMinibatches + ReplayBuffer::Gather into a
//     BatchObservation (target >= 1 million transitions/s; Gather splits a minibatch over the
//     oneTBB threads), and Gather alone against its serial reference;
//   - HDF5 flush throughput of ReplayWriter (Append + Flush + Close), MB/s of uncompressed rows;
//   - rollouts at B = 4,096 on pct-s2 with a random policy, with and without appending every
//     step to a ReplayBuffer (target: appending costs <= 5%).
//   ./build/tests/benchmark/replay_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "model/observation.h"
#include "rollout/batch_policy.h"
#include "rollout/env_batch.h"
#include "train/replay_buffer.h"
#include "train/replay_io.h"

namespace packtree {
namespace {

// A buffer of `batch` x `steps` random-policy transitions on `setting_name`.
std::unique_ptr<train::ReplayBuffer> FillBuffer(const std::string& setting_name, int32_t batch,
                                                int32_t steps, std::string* config_json) {
  const Setting s = *NamedSetting(setting_name);
  train::ReplayCapacity cap;
  cap.transitions = int64_t{batch} * steps;
  cap.boxes = cap.transitions * s.capacity.max_items;
  cap.candidates = cap.transitions * s.capacity.max_candidates;
  auto buffer = std::make_unique<train::ReplayBuffer>(s.bin, cap);
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 3;
  rollout::EnvBatch env(s, o);
  rollout::RandomBatchPolicy policy(3);
  PACKTREE_CHECK(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  for (int32_t k = 0; k < steps; ++k) {
    PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
    const int64_t first = *buffer->AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
    PACKTREE_CHECK(env.Step(actions.data()).ok());
    buffer->SetOutcomes(first, batch, env.rewards(), env.dones());
    for (const auto& e : env.TakeFinished())
      buffer->AddEpisode({e.episode_id, 3, e.utilization, e.num_packed, e.episode_return});
  }
  if (config_json)
    *config_json = "{\"setting\":\"" + setting_name + "\",\"overrides\":[],\"seed\":3}";
  return buffer;
}

const train::ReplayBuffer& SharedBuffer() {  // pct-s2, 256 x 200 = 51,200 transitions
  static std::unique_ptr<train::ReplayBuffer> buffer = FillBuffer("pct-s2", 256, 200, nullptr);
  return *buffer;
}

// One iteration: a seeded shuffle of the whole buffer and a Gather of every minibatch.
void BM_SampleMinibatches(benchmark::State& bm) {
  const train::ReplayBuffer& buffer = SharedBuffer();
  const Setting s = *NamedSetting("pct-s2");
  const int32_t minibatch = static_cast<int32_t>(bm.range(0));
  model::BatchObservation obs;
  model::AllocateObservation(minibatch, s.capacity.max_items, s.capacity.max_candidates, &obs);
  Rng rng(11);
  int64_t transitions = 0;
  for (auto _ : bm) {
    const auto batches = buffer.ShuffledMinibatches(minibatch, rng);
    for (const auto& mb : batches) {
      buffer.Gather(mb.data(), static_cast<int32_t>(mb.size()), &obs);
      benchmark::DoNotOptimize(obs.box_features.data());
      transitions += static_cast<int64_t>(mb.size());
    }
  }
  bm.SetItemsProcessed(transitions);
  bm.counters["transitions"] = static_cast<double>(buffer.size());
}
BENCHMARK(BM_SampleMinibatches)->Arg(256)->Arg(1024)->Unit(benchmark::kMillisecond)->UseRealTime();

// Gather alone over the same seeded minibatches of 256, side by side: arg 0 the simple serial
// reference (GatherReference: LayoutObservation + WriteStateRows per state), arg 1 Gather with
// oneTBB limited to 1 thread, arg 2 Gather on 2 threads (tbb::global_control). Run with
// --benchmark_enable_random_interleaving=true so all three see the same load.
void BM_GatherThreads(benchmark::State& bm) {
  const train::ReplayBuffer& buffer = SharedBuffer();
  const Setting s = *NamedSetting("pct-s2");
  const int64_t mode = bm.range(0);
  const int32_t minibatch = 256;
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, mode == 2 ? 2 : 1);
  model::BatchObservation obs;
  model::AllocateObservation(minibatch, s.capacity.max_items, s.capacity.max_candidates, &obs);
  Rng rng(11);
  const auto batches = buffer.ShuffledMinibatches(minibatch, rng);
  int64_t transitions = 0;
  for (auto _ : bm) {
    for (const auto& mb : batches) {
      if (mode == 0)
        buffer.GatherReference(mb.data(), static_cast<int32_t>(mb.size()), &obs);
      else
        buffer.Gather(mb.data(), static_cast<int32_t>(mb.size()), &obs);
      benchmark::DoNotOptimize(obs.box_features.data());
      transitions += static_cast<int64_t>(mb.size());
    }
  }
  bm.SetItemsProcessed(transitions);
}
BENCHMARK(BM_GatherThreads)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same with the minibatches gathered in parallel (oneTBB, one observation per thread), as a
// data loader would; Gather is a const read of the buffer.
void BM_SampleMinibatchesParallel(benchmark::State& bm) {
  const train::ReplayBuffer& buffer = SharedBuffer();
  const Setting s = *NamedSetting("pct-s2");
  const int32_t minibatch = static_cast<int32_t>(bm.range(0));
  tbb::enumerable_thread_specific<model::BatchObservation> obs([&] {
    model::BatchObservation o;
    model::AllocateObservation(minibatch, s.capacity.max_items, s.capacity.max_candidates, &o);
    return o;
  });
  Rng rng(11);
  int64_t transitions = 0;
  for (auto _ : bm) {
    const auto batches = buffer.ShuffledMinibatches(minibatch, rng);
    tbb::parallel_for(size_t{0}, batches.size(), [&](size_t i) {
      model::BatchObservation& o = obs.local();
      buffer.Gather(batches[i].data(), static_cast<int32_t>(batches[i].size()), &o);
      benchmark::DoNotOptimize(o.box_features.data());
    });
    transitions += buffer.size();
  }
  bm.SetItemsProcessed(transitions);
}
BENCHMARK(BM_SampleMinibatchesParallel)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// One iteration: a new file, Append of the whole buffer, Flush, Close (waits for the disk).
void BM_ReplayFlush(benchmark::State& bm) {
  const train::ReplayBuffer& buffer = SharedBuffer();
  const std::string path = "/tmp/packtree_replay_bench_" + std::to_string(::getpid()) + ".h5";
  train::ReplayWriterOptions o;
  o.deflate_level = static_cast<int32_t>(bm.range(0));
  int64_t raw = 0;
  double file_bytes = 0;
  for (auto _ : bm) {
    auto writer = std::move(train::ReplayWriter::Open(path, "{}", Size3{10, 10, 10}, o)).value();
    PACKTREE_CHECK(writer->Append(buffer).ok());
    PACKTREE_CHECK(writer->Flush().ok());
    PACKTREE_CHECK(writer->Close().ok());
    raw += writer->stats().raw_bytes;
    bm.PauseTiming();
    if (FILE* f = std::fopen(path.c_str(), "rb")) {
      std::fseek(f, 0, SEEK_END);
      file_bytes = static_cast<double>(std::ftell(f));
      std::fclose(f);
    }
    bm.ResumeTiming();
  }
  std::remove(path.c_str());
  bm.SetBytesProcessed(raw);
  bm.SetItemsProcessed(static_cast<int64_t>(bm.iterations()) * buffer.size());
  bm.counters["compression"] =
      file_bytes > 0 ? static_cast<double>(raw) / bm.iterations() / file_bytes : 0.0;
}
BENCHMARK(BM_ReplayFlush)->Arg(0)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

// Batch steps of B = 4,096 pct-s2 episodes (random policy, observations written), with
// (arg 1) or without (arg 0) appending every slot to a ReplayBuffer that is cleared when full.
void BM_RolloutAppend(benchmark::State& bm) {
  const bool append = bm.range(0) != 0;
  const Setting s = *NamedSetting("pct-s2");
  const int32_t batch = 4096;
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 5;
  rollout::EnvBatch env(s, o);
  rollout::RandomBatchPolicy policy(5);
  train::ReplayCapacity cap;  // 16 batch steps; pools sized for the worst case
  cap.transitions = int64_t{batch} * 16;
  cap.boxes = cap.transitions * s.capacity.max_items;
  cap.candidates = cap.transitions * s.capacity.max_candidates;
  std::unique_ptr<train::ReplayBuffer> buffer;
  if (append) buffer = std::make_unique<train::ReplayBuffer>(s.bin, cap);
  PACKTREE_CHECK(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  for (int k = 0; k < 8; ++k) {  // warm up into mid-episode states
    PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
    PACKTREE_CHECK(env.Step(actions.data()).ok());
  }
  int64_t steps = 0;
  for (auto _ : bm) {
    PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
    int64_t first = -1;
    if (append) {
      StatusOr<int64_t> at =
          buffer->AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
      if (!at.ok()) {  // full: a trainer persists and clears between iterations
        buffer->Clear();
        at = buffer->AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
      }
      first = *at;
    }
    PACKTREE_CHECK(env.Step(actions.data()).ok());
    if (append) {
      buffer->SetOutcomes(first, batch, env.rewards(), env.dones());
      for (const auto& e : env.TakeFinished())
        buffer->AddEpisode({e.episode_id, 5, e.utilization, e.num_packed, e.episode_return});
    } else {
      benchmark::DoNotOptimize(env.TakeFinished());
    }
    steps += batch;
  }
  bm.SetItemsProcessed(steps);
}
BENCHMARK(BM_RolloutAppend)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);

// The same comparison on one EnvBatch, alternating steps without and with the append, so both
// see the same load on a shared machine; counters: wall ms per batch step of each kind and the
// slowdown in percent. (Appending reads the states only, so the episodes evolve identically.)
// Arg 0: AppendFromBatch, then Step (two parallel passes); arg 1: AppendAndStep (the copy fused
// into the step's parallel loop, what the trainer runs); arg 2: the control, both kinds plain
// steps (an A/A run: its slowdown is the bias of the pairing itself, i.e. the noise floor).
void BM_RolloutAppendPaired(benchmark::State& bm) {
  const bool fused = bm.range(0) == 1, control = bm.range(0) == 2;
  const Setting s = *NamedSetting("pct-s2");
  const int32_t batch = 4096;
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 5;
  rollout::EnvBatch env(s, o);
  rollout::RandomBatchPolicy policy(5);
  train::ReplayCapacity cap;
  cap.transitions = int64_t{batch} * 16;
  cap.boxes = cap.transitions * s.capacity.max_items;
  cap.candidates = cap.transitions * s.capacity.max_candidates;
  train::ReplayBuffer buffer(s.bin, cap);
  PACKTREE_CHECK(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  for (int k = 0; k < 8; ++k) {
    PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
    PACKTREE_CHECK(env.Step(actions.data()).ok());
  }
  using Clock = std::chrono::steady_clock;
  double plain = 0, with_append = 0;
  int64_t pairs = 0;
  for (auto _ : bm) {
    for (int append = 0; append < 2; ++append) {
      const auto t0 = Clock::now();
      PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
      if (append && buffer.size() + batch > cap.transitions) buffer.Clear();
      if (append && control) {
        PACKTREE_CHECK(env.Step(actions.data()).ok());
      } else if (append && fused) {
        PACKTREE_CHECK(buffer.AppendAndStep(env, actions.data(), nullptr, nullptr, nullptr).ok());
      } else if (append) {
        StatusOr<int64_t> first =
            buffer.AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr);
        PACKTREE_CHECK(first.ok() && env.Step(actions.data()).ok());
        buffer.SetOutcomes(*first, batch, env.rewards(), env.dones());
      } else {
        PACKTREE_CHECK(env.Step(actions.data()).ok());
      }
      if (append) {
        for (const auto& e : env.TakeFinished())
          buffer.AddEpisode({e.episode_id, 5, e.utilization, e.num_packed, e.episode_return});
      } else {
        benchmark::DoNotOptimize(env.TakeFinished());
      }
      (append ? with_append : plain) +=
          std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    }
    ++pairs;
  }
  bm.SetItemsProcessed(pairs * 2 * batch);
  bm.counters["plain_ms"] = plain / pairs;
  bm.counters["append_ms"] = with_append / pairs;
  bm.counters["slowdown_pct"] = 100.0 * (with_append - plain) / plain;
}
BENCHMARK(BM_RolloutAppendPaired)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(4.0);

// AppendFromBatch alone: the (parallel) copy of B = 4,096 mid-episode pct-s2 states into the buffer
// (the buffer is cleared when full, outside the timing).
void BM_AppendFromBatch(benchmark::State& bm) {
  const Setting s = *NamedSetting("pct-s2");
  const int32_t batch = 4096;
  rollout::EnvBatchOptions o;
  o.batch_size = batch;
  o.seed = 5;
  rollout::EnvBatch env(s, o);
  rollout::RandomBatchPolicy policy(5);
  PACKTREE_CHECK(env.Reset().ok());
  std::vector<int32_t> actions(batch);
  for (int k = 0; k < 12; ++k) {
    PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
    PACKTREE_CHECK(env.Step(actions.data()).ok());
  }
  PACKTREE_CHECK(policy.Act(env, actions.data()).ok());
  train::ReplayCapacity cap;
  cap.transitions = int64_t{batch} * 16;
  cap.boxes = cap.transitions * s.capacity.max_items;
  cap.candidates = cap.transitions * s.capacity.max_candidates;
  train::ReplayBuffer buffer(s.bin, cap);
  int64_t boxes = 0, cands = 0;
  for (int32_t b = 0; b < batch; ++b) {
    boxes += env.env(b).num_packed();
    cands += env.env(b).candidates().n;
  }
  for (auto _ : bm) {
    if (buffer.size() + batch > cap.transitions) {
      bm.PauseTiming();
      buffer.Clear();
      bm.ResumeTiming();
    }
    benchmark::DoNotOptimize(
        buffer.AppendFromBatch(env, actions.data(), nullptr, nullptr, nullptr));
  }
  bm.SetItemsProcessed(static_cast<int64_t>(bm.iterations()) * batch);
  bm.counters["boxes_per_state"] = static_cast<double>(boxes) / batch;
  bm.counters["candidates_per_state"] = static_cast<double>(cands) / batch;
}
BENCHMARK(BM_AppendFromBatch)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace packtree
