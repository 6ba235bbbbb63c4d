// The trainer's diffusion proposer (docs/diffusion.md): proposals for a batch of slots (sample on
// the first pass's hbar, project, admit) and the denoiser's epsilon-prediction loss on the
// placements taken, conditioned on the hbar of the stored state's scheme leaves.
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/proposal.h"
#include "train/internal/trainer_impl.h"

namespace packtree::train::internal {

void Trainer::SeedProposalRngs(const rollout::EnvBatch& env, uint64_t seed) {
  for (int32_t b = 0; b < env.size(); ++b)
    proposal_rngs_[b].Seed(EpisodeSeed(seed, env.episode_id(b)),
                           kProposalStream + static_cast<uint64_t>(env.env(b).item_index()));
}

Status Trainer::Propose(rollout::EnvBatch& env, bool dry_run, ProposalCounts* counts,
                        const uint8_t* mask) {
  const int32_t n = env.size(), na = act_model_->spec().denoiser->samples;
  // A masked-out slot offers nothing (its rows are sampled, not projected).
  proposal_offsets_[0] = 0;
  for (int32_t b = 0; b < n; ++b)
    proposal_offsets_[b + 1] = proposal_offsets_[b] + (mask == nullptr || mask[b] ? na : 0);
  const auto row = [&](int32_t b, int32_t k) {
    return proposal_offsets_[b] + k;  // the slot's k-th offered placement
  };
  tbb::parallel_for(0, n, [&](int32_t b) {
    const Environment& e = env.env(b);
    if (proposal_offsets_[b + 1] == proposal_offsets_[b]) return;
    for (int32_t k = 0; k < na; ++k)
      proposal_boxes_[row(b, k)] = ProjectProposal(
          e.state(), e.current_item(), samples_.data() + (int64_t{b} * na + k) * kProposalDim);
  });
  PACKTREE_RETURN_IF_ERROR(env.AdmitCandidates(proposal_boxes_.data(), proposal_offsets_.data(),
                                               CandidateSource::kProposer, admit_results_.data(),
                                               dry_run));
  const int64_t rows = proposal_offsets_[n];
  counts->sampled += rows;
  for (int64_t r = 0; r < rows; ++r) {
    counts->feasible +=
        admit_results_[r] == AdmitResult::kAdmitted || admit_results_[r] == AdmitResult::kDuplicate;
    counts->novel += admit_results_[r] == AdmitResult::kAdmitted;
  }
  return Status::Ok();
}

double Trainer::DenoiserGradient(Lane& lane, const int64_t* idx, int32_t k, int32_t total,
                                 float* grads) {
  PolicyModel& model = *lane.model;
  kernels::Denoiser<float>& den = *model.denoiser();
  const float* params = act_model_->store().data();
  const bool joint = config_.diffusion_condition == "joint";
  const bool by_advantage = config_.diffusion_target == "advantage";
  constexpr int D = kProposalDim;
  // The conditioning: the network's hbar over each stored state's boxes, scheme leaves and item
  // (the first pass of the decision, before the proposals joined). Detached: the rollout's own
  // first-pass hbar where it was kept (parameters at most one update old, like PPO's old
  // log-probabilities); a forward over the stored state only for the rest. Joint: that forward
  // for every row, since its backward carries the denoiser's gradient into the encoder.
  const int32_t dim = act_model_->spec().dim;
  const float* hbar = nullptr;
  lane.recompute.clear();
  const bool recompute_all = joint || config_.diffusion_hbar == "recompute";
  for (int32_t i = 0; i < k; ++i)
    if (recompute_all || !hbar_stored_[idx[i]]) lane.recompute.push_back(idx[i]);
  const auto conditioning_forward = [&](const int64_t* rows, int32_t m) {
    replay_->Gather(rows, m, &lane.cond_obs, /*scheme_leaves_only=*/true);
    lane.lp.resize(std::max<size_t>(lane.lp.size(), lane.cond_obs.num_candidates));
    model.Forward(params, lane.cond_obs, lane.lp.data(), lane.v.data(), joint);
  };
  if (joint) {
    conditioning_forward(idx, k);
    hbar = model.hbar();
    lane.zero_lp.assign(lane.cond_obs.num_candidates, 0.0f);
    lane.zero_v.assign(k, 0.0f);
  } else {
    lane.hbar.resize(int64_t{k} * dim);
    const int32_t m = static_cast<int32_t>(lane.recompute.size());
    if (m > 0) conditioning_forward(lane.recompute.data(), m);
    for (int32_t i = 0, r = 0; i < k; ++i) {
      const float* src = !recompute_all && hbar_stored_[idx[i]]
                             ? transition_hbar_.data() + idx[i] * dim
                             : model.hbar() + int64_t{r++} * dim;
      std::copy_n(src, dim, lane.hbar.data() + int64_t{i} * dim);
    }
    hbar = lane.hbar.data();
  }
  for (auto* v : {&lane.x0, &lane.noise, &lane.xt, &lane.eps, &lane.deps}) v->resize(k * D);
  lane.t.resize(k);
  const int steps = den.config().steps;
  const Size3& bin = setting_.bin;
  for (int32_t i = 0; i < k; ++i) {
    NormalizePlacement(bin, replay_->placement()[idx[i]], lane.x0.data() + int64_t{i} * D);
    // One generator per (run, update, epoch, transition): independent of the lane and thread.
    Rng r(EpisodeSeed(env_seed_ ^ kDiffusionNoiseStream, progress_.updates * 64 + epoch_),
          static_cast<uint64_t>(idx[i]));
    lane.t[i] = 1 + static_cast<int>(r.Below(static_cast<uint64_t>(steps)));
    for (int j = 0; j < D; ++j) lane.noise[int64_t{i} * D + j] = static_cast<float>(r.Normal());
  }
  kernels::DiffusionQSample(den.schedule(), k, D, lane.t.data(), lane.x0.data(), lane.noise.data(),
                            lane.xt.data());
  den.Predict(params, k, lane.xt.data(), lane.t.data(), nullptr, hbar, lane.eps.data());
  double loss = 0;
  const float scale = static_cast<float>(config_.diffusion_coef / total);
  for (int32_t i = 0; i < k; ++i) {
    const double w = by_advantage ? std::max(0.0f, lane.adv[i]) : 1.0;
    for (int j = 0; j < D; ++j) {
      const int64_t a = int64_t{i} * D + j;
      const float e = lane.eps[a] - lane.noise[a];
      loss += w * e * e / D;
      lane.deps[a] = static_cast<float>(scale * w * 2.0 * e / D);
    }
  }
  if (joint) {
    lane.dhbar.resize(int64_t{k} * act_model_->spec().dim);
    den.Backward(params, grads, lane.deps.data(), k, lane.dhbar.data(), nullptr);
    model.Backward(params, grads, lane.zero_lp.data(), lane.zero_v.data(), lane.dhbar.data());
  } else {
    den.Backward(params, grads, lane.deps.data(), k, nullptr, nullptr);
  }
  return loss;
}

}  // namespace packtree::train::internal
