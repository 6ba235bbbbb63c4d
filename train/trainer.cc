#include "train/trainer.h"

#include <oneapi/tbb/info.h>
#include <oneapi/tbb/task_arena.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <optional>

#include "core/proposal.h"
#include "train/internal/trainer_impl.h"

namespace packtree::train {
namespace internal {
namespace {

Status MakeDirs(const std::string& dir) {
  std::string path;
  for (size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!path.empty() && ::mkdir(path.c_str(), 0755) != 0 && errno != EEXIST)
        return IoError(path + ": cannot create the output folder");
    }
    if (i < dir.size()) path.push_back(dir[i]);
  }
  return Status::Ok();
}

}  // namespace

Status Trainer::Setup() {
  const model::ModelSpec spec = ModelSpecOf(config_);
  proposer_ = spec.denoiser.has_value();
  // Scheme none: the proposals are the only leaves, so they take part from the first update.
  diffusion_only_ = setting_.scheme == CandidateScheme::kNone;
  if (diffusion_only_) proposals_from_update_ = 0;
  rollout::EnvBatchOptions eo;
  eo.batch_size = config_.num_envs;
  eo.seed = config_.seed;
  eo.cand_features = spec.cand_features;
  env_ = std::make_unique<rollout::EnvBatch>(setting_, eo);
  const int64_t transitions = int64_t{config_.num_envs} * config_.horizon;
  const int32_t leaves = setting_.capacity.max_leaves();
  ReplayCapacity cap;
  cap.transitions = transitions;
  cap.boxes = transitions * setting_.capacity.max_items;
  cap.candidates = transitions * leaves;
  replay_ = std::make_unique<ReplayBuffer>(setting_.bin, cap);
  act_model_ = std::make_unique<PolicyModel>(
      spec, setting_, std::max(config_.num_envs, config_.val_sequences), false);
  // A2C takes the whole iteration as one minibatch.
  const int32_t max_minibatch =
      config_.algorithm == "a2c" ? static_cast<int32_t>(transitions) : config_.minibatch;
  const int32_t chunk_states = std::min(kGradChunk, max_minibatch);
  decision_chunk_ = std::min(16, chunk_states);
  lanes_.resize(threads_);
  for (Lane& lane : lanes_) {
    lane.model = std::make_unique<PolicyModel>(spec, setting_, chunk_states, true);
    model::AllocateObservation(chunk_states, setting_.capacity.max_items, leaves, &lane.obs,
                               spec.cand_features);
    if (proposer_)
      model::AllocateObservation(chunk_states, setting_.capacity.max_items, leaves, &lane.cond_obs,
                                 spec.cand_features);
  }
  const int32_t max_chunks = (max_minibatch + kGradChunk - 1) / kGradChunk;
  chunk_grads_.resize(max_chunks);
  chunk_stats_.resize(max_chunks);
  Rng init_rng(config_.seed, kInitStream);
  act_model_->Init(init_rng, act_model_->store().data());
  kernels::AdamConfig ac;
  ac.learning_rate = config_.learning_rate;
  ac.max_grad_norm = config_.max_grad_norm;
  adam_ = std::make_unique<kernels::Adam<float>>(act_model_->store().size(), ac);
  for (auto& g : chunk_grads_) g.assign(act_model_->store().size(), 0.0f);
  if (config_.warm_updates > 0 && config_.bc_coef > 0) {
    PACKTREE_ASSIGN_OR_RETURN(heuristic_, MakeHeuristic(config_.warm_heuristic, setting_));
    heuristic_ws_ = std::make_unique<Workspace>(setting_);
  }
  const int32_t max_states = std::max(config_.num_envs, config_.val_sequences);
  log_probs_.resize(int64_t{max_states} * leaves);
  if (proposer_) {
    const int64_t rows = int64_t{max_states} * spec.denoiser->samples;
    samples_.resize(rows * kProposalDim);
    proposal_boxes_.resize(rows);
    admit_results_.resize(rows);
    proposal_offsets_.resize(max_states + 1);
    proposal_rngs_.resize(max_states);
    slot_mask_.resize(max_states);
  }
  values_.resize(std::max(config_.num_envs, config_.val_sequences));
  chosen_log_probs_.resize(config_.num_envs);
  last_values_.resize(config_.num_envs);
  actions_.resize(std::max(config_.num_envs, config_.val_sequences));
  heuristic_actions_.assign(config_.num_envs, -1);
  advantages_.resize(transitions);
  returns_.resize(transitions);
  slot_actions_.resize(config_.num_envs);
  return env_->Reset();
}

StatusOr<TrainResult> Trainer::Run() {
  // The run's own arena: every parallel_for below (EnvBatch, the replay buffer's gathers, the
  // gradient chunks) is called from inside execute() and so runs on at most threads_ threads,
  // without a process-wide tbb::global_control that would also limit the caller's other work.
  threads_ = config_.threads > 0 ? config_.threads : tbb::info::default_concurrency();
  arena_ = std::make_unique<tbb::task_arena>(threads_);
  std::optional<StatusOr<TrainResult>> result;
  arena_->execute([&] { result.emplace(RunInArena()); });
  return std::move(*result);
}

StatusOr<TrainResult> Trainer::RunInArena() {
  PACKTREE_RETURN_IF_ERROR(MakeDirs(options_.out_dir));
  PACKTREE_RETURN_IF_ERROR(Setup());
  if (!options_.resume.empty()) PACKTREE_RETURN_IF_ERROR(Resume(options_.resume));
  TrainResult result;
  result.log_csv = options_.out_dir + "/train_log.csv";
  result.curve_png = options_.out_dir + "/train_curve.png";
  result.best_checkpoint = options_.out_dir + "/checkpoint_best.h5";
  result.last_checkpoint = options_.out_dir + "/checkpoint_last.h5";
  const bool append = !options_.resume.empty();
  if (append) PACKTREE_RETURN_IF_ERROR(RestoreLog(result.log_csv));
  log_.reset(std::fopen(result.log_csv.c_str(), append ? "a" : "w"));
  if (!log_) return IoError(result.log_csv + ": cannot open for writing");
  if (!append) std::fprintf(log_.get(), "%s\n", kTrainLogHeader);
  if (config_.replay_every > 0 && config_.replay_max_transitions > 0) {
    result.replay_file = options_.out_dir +
                         (options_.resume.empty()
                              ? std::string("/replay.h5")
                              : "/replay_from_update_" + std::to_string(progress_.updates) + ".h5");
    PACKTREE_ASSIGN_OR_RETURN(
        replay_writer_, ReplayWriter::Open(result.replay_file, config_.ToJson(), setting_.bin));
  }
  start_ = Clock::now();
  int stale = 0;
  Status status;
  for (;;) {
    if (options_.stop && options_.stop->load()) {
      result.interrupted = true;
      break;
    }
    if (config_.steps > 0 && progress_.env_steps >= config_.steps) break;
    const double wall =
        elapsed_before_ + std::chrono::duration<double>(Clock::now() - start_).count();
    if (config_.minutes > 0 && wall >= 60.0 * config_.minutes) break;
    auto t0 = Clock::now();
    finished_utilization_.clear();
    if (status = Rollout(); !status.ok()) break;
    if (replay_writer_ && progress_.updates % config_.replay_every == 0 &&
        replay_persisted_ < config_.replay_max_transitions) {
      if (status = replay_writer_->Append(*replay_); !status.ok()) break;
      if (status = replay_writer_->Flush(); !status.ok()) break;
      replay_persisted_ += replay_->size();
    }
    auto t1 = Clock::now();
    ComputeAdvantages();
    Update();
    auto t2 = Clock::now();
    progress_.rollout_seconds += std::chrono::duration<double>(t1 - t0).count();
    progress_.update_seconds += std::chrono::duration<double>(t2 - t1).count();
    if (!finished_utilization_.empty()) {
      double s = 0;
      for (double u : finished_utilization_) s += u;
      progress_.train_utilization = s / finished_utilization_.size();
    }
    bool improved = false;
    if (progress_.updates % config_.val_every == 0) {
      StatusOr<double> v = Validate();
      if (!v.ok()) {
        status = v.status();
        break;
      }
      progress_.validation = *v;
      if (*v > progress_.best_validation) {
        progress_.best_validation = *v;
        improved = true;
        stale = 0;
      } else {
        ++stale;
      }
      progress_.validation_seconds += std::chrono::duration<double>(Clock::now() - t2).count();
    }
    progress_.wall_seconds =
        elapsed_before_ + std::chrono::duration<double>(Clock::now() - start_).count();
    progress_.steps_per_second = progress_.env_steps / std::max(1e-9, progress_.wall_seconds);
    curve_.push_back({progress_.env_steps, progress_.wall_seconds, progress_.train_utilization,
                      progress_.validation});
    if (status = WriteLogRow(); !status.ok()) break;
    if (improved && (status = SaveTo(result.best_checkpoint), !status.ok())) break;
    if (progress_.updates % config_.checkpoint_every == 0 &&
        (status = SaveTo(result.last_checkpoint), !status.ok()))
      break;
    if (options_.on_progress) options_.on_progress(progress_);
    if (config_.patience > 0 && stale >= config_.patience) break;
  }
  log_.reset();
  if (replay_writer_) {
    Status closed = replay_writer_->Close();
    if (status.ok()) status = closed;
  }
  if (!status.ok()) return status;
  PACKTREE_RETURN_IF_ERROR(SaveTo(result.last_checkpoint));
  if (progress_.best_validation < 0) PACKTREE_RETURN_IF_ERROR(SaveTo(result.best_checkpoint));
  PACKTREE_RETURN_IF_ERROR(WriteCurvePng(result.curve_png, setting_.name, curve_));
  result.last = progress_;
  return result;
}

}  // namespace internal

StatusOr<TrainResult> Train(const TrainConfig& config, const TrainOptions& options) {
  PACKTREE_RETURN_IF_ERROR(config.Validate());
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, config.ResolveSetting());
  internal::Trainer trainer(config, setting, options);
  return trainer.Run();
}

}  // namespace packtree::train
