// The trainer's rollout side: one iteration of every slot into the replay buffer, GAE advantages
// and returns, and the greedy validation on its fixed set.
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>

#include "core/proposal.h"
#include "train/internal/trainer_impl.h"

namespace packtree::train::internal {
namespace {

// Index of the candidate drawn from a log-softmax row (n >= 1) with a uniform u in [0, 1).
int32_t SampleRow(const float* log_probs, int32_t n, double u) {
  double acc = 0;
  for (int32_t i = 0; i < n; ++i) {
    acc += std::exp(static_cast<double>(log_probs[i]));
    if (u < acc) return i;
  }
  return n - 1;
}

}  // namespace

Status Trainer::Rollout() {
  const int32_t n = local_envs_;
  const bool bc = heuristic_ && progress_.updates < config_.warm_updates;
  replay_->Clear();
  proposal_counts_ = {};
  const bool open = proposals_open();
  last_step_first_ = -1;
  for (int32_t t = 0; t < config_.horizon; ++t) {
    // The decision inherited from the last rollout had its first pass before that update.
    const bool inherited = t == 0 && decision_ready_;
    if (inherited) {
      // The last rollout resolved this decision (its leaves are admitted): only the second pass
      // runs again, with the updated parameters.
      DecisionForward(env_->observation(), values_.data());
    } else {
      PACKTREE_RETURN_IF_ERROR(DecisionPasses(*env_, env_seed_, /*test_when_closed=*/true,
                                              &proposal_counts_, /*rollout=*/true));
    }
    decision_ready_ = false;
    const model::BatchObservation& obs = env_->observation();
    for (int32_t b = 0; b < n; ++b) {
      const int32_t c0 = obs.cand_offsets[b], nc = obs.cand_offsets[b + 1] - c0;
      actions_[b] = SampleRow(log_probs_.data() + c0, nc, rng_.NextDouble());
      chosen_log_probs_[b] = log_probs_[c0 + actions_[b]];
      if (proposer_) {
        const CandidateSet& leaves = env_->env(b).candidates();
        if (open) {
          ++proposal_counts_.decisions;
          proposal_counts_.picked +=
              leaves.source[actions_[b]] == static_cast<uint8_t>(CandidateSource::kProposer);
        }
        // A resume cannot regenerate proposals: the in-flight episodes keep their placements.
        const Box3 p = leaves.placement(actions_[b]);
        slot_actions_[b].insert(slot_actions_[b].end(), {p.x, p.y, p.z, p.l, p.w, p.h});
      } else {
        slot_actions_[b].push_back(actions_[b]);
      }
      heuristic_actions_[b] = -1;
      if (bc) {
        const Environment& env = env_->BindWorkspace(b, heuristic_ws_.get());
        Rng hr(env_seed_ + static_cast<uint64_t>(env_->episode_id(b)), env.item_index());
        // A heuristic placement outside the candidates gives this step no imitation label (-1).
        const StatusOr<int32_t> a =
            CandidateIndex(heuristic_->Decide(env, hr), env.candidates(), heuristic_->name());
        heuristic_actions_[b] = a.ok() ? *a : -1;
      }
    }
    // The append runs inside the step's parallel loop (ReplayBuffer::AppendAndStep).
    PACKTREE_ASSIGN_OR_RETURN(
        last_step_first_,
        replay_->AppendAndStep(*env_, actions_.data(), values_.data(), chosen_log_probs_.data(),
                               heuristic_actions_.data()));
    if (proposer_) {
      const int32_t dim = act_model_->spec().dim;
      std::copy_n(decision_hbar_.begin(), int64_t{n} * dim,
                  transition_hbar_.begin() + last_step_first_ * dim);
      std::fill_n(hbar_stored_.begin() + last_step_first_, n, inherited ? 0 : 1);
    }
    for (int32_t b = 0; b < n; ++b)
      if (env_->dones()[b]) slot_actions_[b].clear();
    RecordFinished();
  }
  // Bootstrap values of the states after the horizon. Scheme none: the next decision is resolved
  // first (its proposals, and the ends they reveal mark the last steps done), and its second pass
  // gives the values.
  if (diffusion_only_) {
    PACKTREE_RETURN_IF_ERROR(DecisionPasses(*env_, env_seed_, /*test_when_closed=*/true,
                                            &proposal_counts_, /*rollout=*/true));
    std::copy_n(values_.begin(), n, last_values_.begin());
    decision_ready_ = true;
  } else {
    DecisionForward(env_->observation(), last_values_.data());
  }
  progress_.env_steps += int64_t{config_.num_envs} * config_.horizon;  // over every rank
  if (proposer_) {
    ProposalCounts c = proposal_counts_;  // over every rank
    int64_t sums[] = {c.sampled, c.feasible, c.novel, c.decisions, c.picked};
    SumOverRanks(sums, "proposal counts");
    c = {sums[0], sums[1], sums[2], sums[3], sums[4]};
    progress_.proposal_feasible = c.sampled > 0 ? static_cast<double>(c.feasible) / c.sampled : 0;
    progress_.proposal_novel = c.feasible > 0 ? static_cast<double>(c.novel) / c.feasible : 0;
    progress_.proposal_picked = c.decisions > 0 ? static_cast<double>(c.picked) / c.decisions : 0;
    // The gate (the paper's heuristics as early-training constraints): the proposals join once
    // the warm start is over and the iteration's feasibility rate reaches diffusion_join.
    if (!open && !bc && progress_.proposal_feasible >= config_.diffusion_join &&
        config_.diffusion_join <= 1.0)
      proposals_from_update_ = progress_.updates;
    progress_.proposals_joined = proposals_open();
  }
  return Status::Ok();
}

void Trainer::ComputeAdvantages() {
  const int32_t n = local_envs_, T = config_.horizon;
  const auto& value = replay_->value();
  const auto& reward = replay_->reward();
  const auto& done = replay_->done();
  const double g = config_.gamma, lam = config_.algorithm == "a2c" ? 1.0 : config_.gae_lambda;
  for (int32_t b = 0; b < n; ++b) {
    double next_value = last_values_[b], adv = 0;
    for (int32_t t = T - 1; t >= 0; --t) {
      const int64_t i = int64_t{t} * n + b;
      const double nonterminal = done[i] ? 0.0 : 1.0;
      const double delta = reward[i] + g * next_value * nonterminal - value[i];
      adv = delta + g * lam * nonterminal * adv;
      advantages_[i] = static_cast<float>(adv);
      returns_[i] = static_cast<float>(adv + value[i]);
      next_value = value[i];
    }
  }
  // Normalise the advantages over the iteration, with the mean and deviation over every rank
  // (each rank's sums, added in the fixed order of Communicator::AllReduceSum).
  const int64_t m = int64_t{n} * T, global_m = m * ranks_;
  double mean = 0, var = 0;
  for (int64_t i = 0; i < m; ++i) mean += advantages_[i];
  SumOverRanks(std::span<double>(&mean, 1), "advantage mean");
  mean /= global_m;
  for (int64_t i = 0; i < m; ++i) var += (advantages_[i] - mean) * (advantages_[i] - mean);
  SumOverRanks(std::span<double>(&var, 1), "advantage deviation");
  const double inv = 1.0 / (std::sqrt(var / global_m) + 1e-8);
  for (int64_t i = 0; i < m; ++i)
    advantages_[i] = static_cast<float>((advantages_[i] - mean) * inv);
}

void Trainer::RecordFinished() {
  for (const auto& f : env_->TakeFinished()) {
    finished_utilization_.push_back(f.utilization);
    replay_->AddEpisode({f.episode_id, env_seed_, f.utilization, f.num_packed, f.episode_return});
    ++episodes_;
  }
}

Status Trainer::DecisionPasses(rollout::EnvBatch& env, uint64_t seed, bool test_when_closed,
                               ProposalCounts* counts, bool rollout) {
  const bool propose = proposer_ && (proposals_open() || test_when_closed);
  if (propose) SeedProposalRngs(env, seed);
  DecisionForward(env.observation(), values_.data(), propose ? proposal_rngs_.data() : nullptr);
  if (!propose) return Status::Ok();
  // The first pass's hbar conditions the denoiser; with the proposals joined, the second pass
  // over all leaves decides (docs/diffusion.md).
  PACKTREE_RETURN_IF_ERROR(Propose(env, !proposals_open(), counts));
  if (!proposals_open()) return Status::Ok();
  // Scheme none: a slot whose item got no leaf ends its episode there; reset, it shows the first
  // item of its next episode, which gets its own first pass and proposals (the other slots keep
  // theirs). On an empty container every projected sample is admissible, so one more round ends
  // it; the bound only guards against a broken generator.
  for (int round = 0; diffusion_only_; ++round) {
    PACKTREE_ASSIGN_OR_RETURN(const int32_t ended, env.EndWithoutLeaves(slot_mask_.data()));
    if (ended == 0) break;
    if (round == 8)
      return FailedPrecondition("the proposer had no admissible placement for " +
                                std::to_string(ended) +
                                " first items of fresh episodes, 8 times in a row");
    if (rollout) {
      for (int32_t b = 0; b < env.size(); ++b) {
        if (!slot_mask_[b]) continue;
        // The end belongs to the slot's last stored step (an episode reset in this call has none).
        if (round == 0 && last_step_first_ >= 0) replay_->MarkDone(last_step_first_ + b);
        slot_actions_[b].clear();
      }
      RecordFinished();
    }
    env.Observe();
    SeedProposalRngs(env, seed);
    DecisionForward(env.observation(), values_.data(), proposal_rngs_.data(), slot_mask_.data());
    PACKTREE_RETURN_IF_ERROR(Propose(env, false, counts, slot_mask_.data()));
  }
  env.Observe();
  DecisionForward(env.observation(), values_.data());
  return Status::Ok();
}

void Trainer::DecisionForward(const model::BatchObservation& obs, float* values, Rng* rngs,
                              const uint8_t* mask) {
  const int32_t n = obs.num_states, chunk = decision_chunk_;
  const int32_t chunks = (n + chunk - 1) / chunk;
  const int64_t per_state = rngs ? int64_t{act_model_->spec().denoiser->samples} * kProposalDim : 0;
  const float* params = act_model_->store().data();
  const int lanes = std::min<int>(threads_, chunks);
  std::atomic<int32_t> next{0};
  // Chunks go to whichever lane is free; a chunk's results depend on its states only.
  tbb::parallel_for(0, lanes, [&](int lane_id) {
    Lane& lane = lanes_[lane_id];
    for (int32_t c; (c = next.fetch_add(1, std::memory_order_relaxed)) < chunks;) {
      const int32_t first = c * chunk, count = std::min(chunk, n - first);
      if (mask && std::none_of(mask + first, mask + first + count, [](uint8_t m) { return m; }))
        continue;
      model::SliceObservation(obs, first, count, &lane.obs);
      lane.model->Forward(params, lane.obs, log_probs_.data() + obs.cand_offsets[first],
                          values + first, false);
      if (rngs) {
        lane.model->SampleDenoiser(params, rngs + first, samples_.data() + first * per_state);
        // The hbar that conditioned these samples, kept for the denoiser's loss (masked-out
        // states keep theirs: their observation now holds their proposals).
        const int32_t dim = act_model_->spec().dim;
        for (int32_t i = 0; i < count; ++i)
          if (mask == nullptr || mask[first + i])
            std::copy_n(lane.model->hbar() + int64_t{i} * dim, dim,
                        decision_hbar_.begin() + int64_t{first + i} * dim);
      }
    }
  });
}

StatusOr<double> Trainer::Validate() {
  // This rank's share: episodes [val_first_, val_first_ + val_count_) of the validation set.
  const int32_t v = val_count_;
  rollout::EnvBatchOptions eo;
  eo.batch_size = v;
  eo.seed = config_.val_seed;
  eo.first_episode_id = val_first_;
  eo.cand_features = act_model_->spec().cand_features;
  rollout::EnvBatch val(setting_, eo);
  PACKTREE_RETURN_IF_ERROR(val.Reset());
  std::vector<double> uti(v, -1.0);
  int32_t remaining = v;
  ProposalCounts unused;
  while (remaining > 0) {
    PACKTREE_RETURN_IF_ERROR(
        DecisionPasses(val, config_.val_seed, /*test_when_closed=*/false, &unused));
    const model::BatchObservation& obs = val.observation();
    for (int32_t b = 0; b < v; ++b)
      actions_[b] = model::GreedyCandidate(log_probs_.data() + obs.cand_offsets[b],
                                           obs.cand_offsets[b + 1] - obs.cand_offsets[b]);
    PACKTREE_RETURN_IF_ERROR(val.Step(actions_.data()));
    for (const auto& f : val.TakeFinished()) {
      const int64_t k = f.episode_id - val_first_;
      if (k < v && uti[k] < 0) {
        uti[k] = f.utilization;
        --remaining;
      }
    }
  }
  // Every rank's utilizations in episode order, summed in that order: the single process's mean.
  std::vector<std::string> shares;
  PACKTREE_RETURN_IF_ERROR(comm_.AllGatherBytes(
      std::string(reinterpret_cast<const char*>(uti.data()), uti.size() * sizeof(double)), &shares,
      "validation"));
  double mean = 0;
  for (const std::string& share : shares)
    for (size_t i = 0; i + sizeof(double) <= share.size(); i += sizeof(double)) {
      double u;
      std::memcpy(&u, share.data() + i, sizeof u);
      mean += u;
    }
  return mean / config_.val_sequences;
}

}  // namespace packtree::train::internal
