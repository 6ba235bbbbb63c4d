// The trainer's persistent state: checkpoints (save and resume, docs/checkpoint_format.md) and the
// CSV training log (restored on a resume).
#include <algorithm>
#include <cstring>
#include <fstream>

#include "core/formats.h"
#include "model/checkpoint.h"
#include "model/observation.h"
#include "train/internal/trainer_impl.h"

namespace packtree::train::internal {

Status Trainer::SaveTo(const std::string& path) {
  Checkpoint c;
  c.config_json = config_.ToJson();
  c.param_names = act_model_->ParamNames();
  c.param_rows = act_model_->ParamRows();
  c.param_cols = act_model_->ParamCols();
  const float* p = act_model_->store().data();
  c.params.assign(p, p + act_model_->store().size());
  c.adam_m = adam_->first_moment();
  c.adam_v = adam_->second_moment();
  c.adam_step = adam_->step();
  c.env_steps = progress_.env_steps;
  c.updates = progress_.updates;
  c.episodes = episodes_;  // summed over the ranks below
  c.best_validation = progress_.best_validation;
  uint64_t s[4];
  rng_.GetState(s);
  c.rng_state.assign(s, s + 4);
  // Slots: the episode count k of each and the actions of its current episode, so a resume
  // rebuilds every in-flight episode exactly; then the wall time and its split.
  const int32_t n = local_envs_;
  for (int32_t b = 0; b < n; ++b) c.slot_episodes.push_back((env_->episode_id(b) - b) / n);
  c.slot_actions = slot_actions_;
  if (decision_ready_) {  // scheme none: the next decision's leaves are already admitted
    for (int32_t b = 0; b < n; ++b) {
      const CandidateSet& leaves = env_->env(b).candidates();
      std::vector<int32_t>& list = c.slot_actions[b];
      list.insert(list.end(), {rollout::kPendingLeaves, leaves.n, 0, 0, 0, 0});
      for (int32_t i = 0; i < leaves.n; ++i) {
        const Box3 p = leaves.placement(i);
        list.insert(list.end(), {p.x, p.y, p.z, p.l, p.w, p.h});
      }
    }
  }
  const auto ms = [](double seconds) { return static_cast<int64_t>(seconds * 1000.0); };
  c.wall_ms = ms(progress_.wall_seconds);
  c.rollout_ms = ms(progress_.rollout_seconds);
  c.update_ms = ms(progress_.update_seconds);
  c.validation_ms = ms(progress_.validation_seconds);
  c.split_since_ms = ms(progress_.split_since_seconds);
  c.proposals_from_update = proposals_from_update_;
  PACKTREE_RETURN_IF_ERROR(GatherRankState(&c));
  if (!writer()) return Status::Ok();
  return SaveCheckpoint(path, c);
}

namespace {
// The first layer of the candidate nodes' embedding (kernels/policy.cc: node type 1).
constexpr char kCandidateEmbeddingInput[] = "policy.embed.type1.0.w";
}  // namespace

Status Trainer::InitFrom(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(Checkpoint c, LoadCheckpoint(path));
  const kernels::ParameterStore<float>& store = act_model_->store();
  std::vector<int64_t> offsets(c.param_names.size() + 1, 0);
  for (size_t i = 0; i < c.param_names.size(); ++i)
    offsets[i + 1] = offsets[i] + int64_t{c.param_rows[i]} * c.param_cols[i];
  int copied = 0;
  bool origin_row = false;
  std::string kept;
  for (int t = 0; t < store.num_tensors(); ++t) {
    const std::string& name = store.name(t);
    const auto at = std::find(c.param_names.begin(), c.param_names.end(), name);
    if (at == c.param_names.end()) {
      kept += (kept.empty() ? "" : ", ") + name;
      continue;
    }
    const size_t i = static_cast<size_t>(at - c.param_names.begin());
    const auto& slice = store.slice(t);
    float* dst = act_model_->store().data() + slice.offset;
    // A proposer network from an EMS-only policy: the candidate embedding's first layer has one
    // more input row, the origin feature (the last candidate column, model/observation.h). It
    // starts at zero, so the network starts as the policy, proposals looking like scheme leaves.
    if (name == kCandidateEmbeddingInput && c.param_rows[i] == model::kCandFeatures &&
        slice.rows == model::kCandFeaturesWithOrigin && c.param_cols[i] == slice.cols) {
      std::copy(c.params.begin() + offsets[i], c.params.begin() + offsets[i + 1], dst);
      std::fill(dst + offsets[i + 1] - offsets[i], dst + slice.size(), 0.0f);
      origin_row = true;
      ++copied;
      continue;
    }
    if (c.param_rows[i] != slice.rows || c.param_cols[i] != slice.cols)
      return InvalidArgument(
          path + ": tensor '" + name + "' is " + std::to_string(c.param_rows[i]) + " x " +
          std::to_string(c.param_cols[i]) + ", this network's is " + std::to_string(slice.rows) +
          " x " + std::to_string(slice.cols) +
          " (init_policy needs the same encoder, widths and candidate features)");
    std::copy(c.params.begin() + offsets[i], c.params.begin() + offsets[i + 1], dst);
    ++copied;
  }
  if (copied == 0)
    return InvalidArgument(path + ": no tensor of this network in the file (init_policy)");
  if (rank_ == 0)
    std::fprintf(stderr, "init_policy %s: %d of %d tensors%s%s%s\n", path.c_str(), copied,
                 store.num_tensors(),
                 origin_row ? " (the origin feature's weights start at zero)" : "",
                 kept.empty() ? "" : "; initialised fresh: ", kept.c_str());
  return Status::Ok();
}

Status Trainer::Resume(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(Checkpoint c,
                            LoadCheckpoint(path, act_model_->ParamNames(), act_model_->ParamRows(),
                                           act_model_->ParamCols()));
  std::copy(c.params.begin(), c.params.end(), act_model_->store().data());
  if (c.adam_m.size() == adam_->first_moment().size()) {
    adam_->first_moment() = c.adam_m;
    adam_->second_moment() = c.adam_v;
  }
  adam_->set_step(c.adam_step);
  progress_.env_steps = c.env_steps;
  progress_.updates = c.updates;
  progress_.best_validation = c.best_validation;
  episodes_ = rank_ == 0 ? c.episodes : 0;  // the sum over the ranks stays c.episodes
  if (c.rng_state.size() % 4 != 0 || c.rng_state.empty())
    return DataLoss(path + ": generator state missing");
  // One generator per rank (GatherRankState).
  if (c.rng_state.size() != 4 * static_cast<size_t>(ranks_))
    return InvalidArgument(path + ": written by a run of " +
                           std::to_string(c.rng_state.size() / 4) + " rank(s), this run has " +
                           std::to_string(ranks_) + ": resume with the same rank count");
  rng_.SetState(c.rng_state.data() + 4 * rank_);
  const int32_t n = config_.num_envs;
  if (c.slot_episodes.empty())
    return InvalidArgument(path + ": holds no rollout state (not written by packtree train)");
  if (c.slot_episodes.size() != static_cast<size_t>(n))
    return InvalidArgument(path + ": written with num_envs " +
                           std::to_string(c.slot_episodes.size()) + ", the config asks for " +
                           std::to_string(n));
  // This rank's slots: global slots [rank * local_envs_, (rank + 1) * local_envs_).
  const auto first = static_cast<size_t>(rank_) * local_envs_;
  c.slot_episodes = std::vector<int64_t>(c.slot_episodes.begin() + first,
                                         c.slot_episodes.begin() + first + local_envs_);
  slot_actions_.assign(c.slot_actions.begin() + first,
                       c.slot_actions.begin() + first + local_envs_);
  elapsed_before_ = c.wall_ms / 1000.0;
  // A resume that is already past its budget runs no update; it reports the checkpoint's state.
  progress_.wall_seconds = elapsed_before_;
  progress_.steps_per_second = progress_.env_steps / std::max(1e-9, elapsed_before_);
  progress_.rollout_seconds = c.rollout_ms / 1000.0;
  progress_.update_seconds = c.update_ms / 1000.0;
  progress_.validation_seconds = c.validation_ms / 1000.0;
  progress_.split_since_seconds = c.split_since_ms / 1000.0;
  proposals_from_update_ = c.proposals_from_update;
  progress_.proposals_joined = proposals_open();
  // With the proposer, each slot's list holds the placements made (6 integers a step), and under
  // scheme none the leaves of the decision in flight (a kPendingLeaves record and its leaves).
  if (!proposer_) return env_->Restore(c.slot_episodes, slot_actions_);
  PACKTREE_RETURN_IF_ERROR(env_->RestorePlacements(c.slot_episodes, slot_actions_));
  decision_ready_ = false;
  for (auto& list : slot_actions_)
    for (size_t k = 0; k < list.size(); k += 6)
      if (list[k] == rollout::kPendingLeaves) {
        list.resize(k);
        decision_ready_ = true;
        break;
      }
  return Status::Ok();
}

// A data-parallel checkpoint holds every rank's rollout state in rank order: the slots as the
// global slots r * local_envs + b, the generators as rng_state[4 r .. 4 r + 4), and the episode
// count summed. One rank: the checkpoint is the single process's.
Status Trainer::GatherRankState(Checkpoint* c) {
  if (ranks_ == 1) return Status::Ok();
  std::string mine;
  const auto put = [&mine](const void* data, size_t bytes) {
    mine.append(static_cast<const char*>(data), bytes);
  };
  put(c->rng_state.data(), c->rng_state.size() * sizeof(uint64_t));
  put(&c->episodes, sizeof c->episodes);
  for (int32_t b = 0; b < local_envs_; ++b) {
    const int64_t count = static_cast<int64_t>(c->slot_actions[b].size());
    put(&c->slot_episodes[b], sizeof(int64_t));
    put(&count, sizeof count);
    put(c->slot_actions[b].data(), count * sizeof(int32_t));
  }
  std::vector<std::string> all;
  PACKTREE_RETURN_IF_ERROR(comm_.AllGatherBytes(mine, &all, "checkpoint state"));
  c->rng_state.clear();
  c->slot_episodes.clear();
  c->slot_actions.clear();
  c->episodes = 0;
  for (const std::string& part : all) {
    size_t at = 0;
    const auto get = [&](void* out, size_t bytes) {
      PACKTREE_CHECK(at + bytes <= part.size());
      if (bytes > 0) std::memcpy(out, part.data() + at, bytes);  // an empty slot: out is null
      at += bytes;
    };
    uint64_t state[4];
    get(state, sizeof state);
    c->rng_state.insert(c->rng_state.end(), state, state + 4);
    int64_t episodes = 0;
    get(&episodes, sizeof episodes);
    c->episodes += episodes;
    for (int32_t b = 0; b < local_envs_; ++b) {
      int64_t k = 0, count = 0;
      get(&k, sizeof k);
      get(&count, sizeof count);
      std::vector<int32_t> actions(static_cast<size_t>(count));
      get(actions.data(), count * sizeof(int32_t));
      c->slot_episodes.push_back(k);
      c->slot_actions.push_back(std::move(actions));
    }
  }
  return Status::Ok();
}

Status Trainer::RestoreLog(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Ok();  // resumed into a new folder: the log starts here
  std::string line, kept = std::string(kTrainLogHeader) + "\n";
  std::getline(in, line);  // the header
  int64_t row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    int64_t update = 0;
    CurvePoint point;
    if (!ParseCurveRow(line, &update, &point))
      return InvalidArgument(path + ":" + std::to_string(row) +
                             ": not a train_log.csv row (resume into another --out folder)");
    if (update > progress_.updates) break;  // logged after the checkpoint: redone now
    kept += line + "\n";
    curve_.push_back(point);
    progress_.train_utilization = point.train_utilization;
    if (point.validation >= 0) progress_.validation = point.validation;
  }
  in.close();
  return WriteFileAtomically(path, kept);  // a failure leaves the old log whole
}

Status Trainer::WriteLogRow() {
  const TrainProgress& p = progress_;
  std::FILE* log = log_.get();
  std::fprintf(
      log, "%lld,%lld,%.3f,%.1f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f,%.6f,%.4f,%.4f,%.4f,%d\n",
      static_cast<long long>(p.updates), static_cast<long long>(p.env_steps), p.wall_seconds,
      p.steps_per_second, p.train_utilization, p.validation, p.best_validation, p.policy_loss,
      p.value_loss, p.entropy, p.approx_kl, p.bc_coef, p.diffusion_loss, p.proposal_feasible,
      p.proposal_novel, p.proposal_picked, p.proposals_joined ? 1 : 0);
  if (std::ferror(log) || std::fflush(log) != 0)
    return IoError(options_.out_dir + "/train_log.csv: cannot write (disk full?)");
  return Status::Ok();
}

}  // namespace packtree::train::internal
