// The trainer's update: PPO (or A2C) minibatches cut into fixed kGradChunk chunks, each chunk's
// gradient in its own buffer, summed along a fixed pairwise tree, then the Adam step.
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "train/internal/trainer_impl.h"

namespace packtree::train::internal {
namespace {

// Sums buffers[0..n) into buffers[0] along the aligned binary tree over the chunk ids: at stride
// s = 1, 2, 4, ... chunk c (a multiple of 2s) adds chunk c + s. Each parameter's additions happen
// in the same order for any schedule; a block of 2^j consecutive chunk ids starting at a multiple
// of 2^j is one subtree, so ranks holding such blocks could reduce locally and combine the partial
// sums along the same tree. The sum covers [0, np) in parallel blocks (each element's order is
// fixed, so the split does not matter).
void ReduceChunks(std::vector<std::vector<float>>& buffers, int32_t n, int64_t np) {
  for (int32_t s = 1; s < n; s *= 2) {
    tbb::parallel_for(int64_t{0}, (np + 4095) / 4096, [&](int64_t block) {
      const int64_t i0 = block * 4096, i1 = std::min(np, i0 + 4096);
      for (int32_t c = 0; c + s < n; c += 2 * s) {
        float* dst = buffers[c].data();
        const float* src = buffers[c + s].data();
        for (int64_t i = i0; i < i1; ++i) dst[i] += src[i];
      }
    });
  }
}

}  // namespace

void Trainer::ChunkGradient(int lane_id, int32_t chunk, const std::vector<int64_t>& batch,
                            int32_t c0, int32_t k, double bc_coef, const kernels::PpoConfig& ppo) {
  const bool a2c = config_.algorithm == "a2c";
  // The minibatch over every rank: the ranks' minibatches have the same size (ShuffledMinibatches
  // of equal replay buffers and equal shares of the minibatch).
  const int32_t total = static_cast<int32_t>(batch.size()) * ranks_;
  Lane& lane = lanes_[lane_id];
  PolicyModel& model = *lane.model;
  model::BatchObservation& obs = lane.obs;
  const int64_t* idx = batch.data() + c0;
  replay_->Gather(idx, k, &obs);
  lane.lp.resize(obs.num_candidates);
  lane.dlp.resize(obs.num_candidates);
  for (auto* v : {&lane.v, &lane.dv, &lane.old_lp, &lane.adv, &lane.ret, &lane.old_v}) v->resize(k);
  lane.act.resize(k);
  for (int32_t i = 0; i < k; ++i) {
    lane.act[i] = replay_->action()[idx[i]];
    lane.old_lp[i] = replay_->log_prob()[idx[i]];
    lane.adv[i] = advantages_[idx[i]];
    lane.ret[i] = returns_[idx[i]];
    lane.old_v[i] = replay_->value()[idx[i]];
  }
  const float* params = act_model_->store().data();
  model.Forward(params, obs, lane.lp.data(), lane.v.data(), true);
  const kernels::PpoStats st =
      kernels::PpoLoss(k, obs.cand_offsets.data(), lane.lp.data(), nullptr, lane.act.data(),
                       lane.old_lp.data(), lane.adv.data(), ppo, lane.dlp.data());
  const double vl =
      kernels::ValueLoss(k, lane.v.data(), lane.ret.data(), a2c ? nullptr : lane.old_v.data(),
                         config_.value_clip, lane.dv.data());
  // Losses are means over the chunk; scale to a mean over the whole minibatch.
  const float w = static_cast<float>(k) / total;
  for (float& x : lane.dlp) x *= w;
  for (float& x : lane.dv) x *= static_cast<float>(w * config_.value_coef);
  if (bc_coef > 0) {
    for (int32_t i = 0; i < k; ++i) {
      const int32_t h = replay_->heuristic_action()[idx[i]];
      if (h >= 0) lane.dlp[obs.cand_offsets[i] + h] -= static_cast<float>(bc_coef / total);
    }
  }
  std::vector<float>& grads = chunk_grads_[chunk];
  std::fill(grads.begin(), grads.end(), 0.0f);
  model.Backward(params, grads.data(), lane.dlp.data(), lane.dv.data());
  const double dl = proposer_ && config_.diffusion_coef > 0
                        ? DenoiserGradient(lane, idx, k, total, grads.data())
                        : 0.0;
  chunk_stats_[chunk] = {st.policy_loss * k, vl * k, st.entropy * k, st.approx_kl * k, dl};
}

void Trainer::Update() {
  const bool a2c = config_.algorithm == "a2c";
  const int epochs = a2c ? 1 : config_.epochs;
  const int32_t mb = a2c ? static_cast<int32_t>(replay_->size()) : config_.minibatch / ranks_;
  const double bc_coef =
      heuristic_ && progress_.updates < config_.warm_updates
          ? config_.bc_coef * (1.0 - static_cast<double>(progress_.updates) / config_.warm_updates)
          : 0.0;
  adam_->set_learning_rate(config_.LearningRateAt(progress_.env_steps));
  kernels::PpoConfig ppo;
  ppo.clip = a2c ? 1e9 : config_.clip;
  ppo.entropy_coef = config_.entropy_coef;
  float* params = act_model_->store().data();
  double sum_pl = 0, sum_vl = 0, sum_ent = 0, sum_kl = 0, sum_dl = 0;
  int64_t count = 0;
  for (int epoch = 0; epoch < epochs; ++epoch) {
    epoch_ = epoch;
    const auto batches = replay_->ShuffledMinibatches(mb, rng_);
    for (const auto& batch : batches) {
      // Fixed chunks (kGradChunk), computed by whichever lane is free, reduced in a fixed tree.
      const int32_t total = static_cast<int32_t>(batch.size());
      const int32_t chunks = (total + kGradChunk - 1) / kGradChunk;
      PACKTREE_CHECK(chunks <= static_cast<int32_t>(chunk_grads_.size()));
      const int lanes = std::min<int>(threads_, chunks);
      std::atomic<int32_t> next{0};
      tbb::parallel_for(0, lanes, [&](int lane) {
        for (int32_t c; (c = next.fetch_add(1, std::memory_order_relaxed)) < chunks;) {
          const int32_t c0 = c * kGradChunk;
          ChunkGradient(lane, c, batch, c0, std::min(kGradChunk, total - c0), bc_coef, ppo);
        }
      });
      ReduceChunks(chunk_grads_, chunks, act_model_->store().size());
      // Every rank's minibatch sum, in the fixed order over the ranks: the same step everywhere.
      if (ranks_ > 1) {
        const auto t0 = Clock::now();
        std::vector<float>& g = chunk_grads_[0];
        const Status st =
            comm_.AllReduceSum(std::span<float>(g.data(), act_model_->store().size()), "gradient");
        if (!st.ok()) Fatal(st);
        progress_.reduce_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
        progress_.reduce_bytes += static_cast<int64_t>(act_model_->store().size() * sizeof(float));
      }
      adam_->Step(params, chunk_grads_[0].data());
      for (int32_t c = 0; c < chunks; ++c) {
        sum_pl += chunk_stats_[c].pl;
        sum_vl += chunk_stats_[c].vl;
        sum_ent += chunk_stats_[c].ent;
        sum_kl += chunk_stats_[c].kl;
        sum_dl += chunk_stats_[c].dl;
      }
      count += total;
    }
  }
  double sums[] = {sum_pl, sum_vl, sum_ent, sum_kl, sum_dl};
  SumOverRanks(sums, "loss statistics");
  sum_pl = sums[0], sum_vl = sums[1], sum_ent = sums[2], sum_kl = sums[3], sum_dl = sums[4];
  count *= ranks_;
  progress_.policy_loss = sum_pl / count;
  progress_.value_loss = sum_vl / count;
  progress_.entropy = sum_ent / count;
  progress_.approx_kl = sum_kl / count;
  progress_.diffusion_loss = sum_dl / count;
  progress_.bc_coef = bc_coef;
  ++progress_.updates;
}

}  // namespace packtree::train::internal
