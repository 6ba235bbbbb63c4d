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
  // A data-parallel run splits the global num_envs and minibatch evenly over the ranks, and the
  // validation set into contiguous shares (docs/cluster.md).
  if (config_.num_envs % ranks_ != 0)
    return InvalidArgument("num_envs " + std::to_string(config_.num_envs) +
                           " is not a multiple of the " + std::to_string(ranks_) + " ranks");
  if (config_.algorithm == "ppo" && config_.minibatch % ranks_ != 0)
    return InvalidArgument("minibatch " + std::to_string(config_.minibatch) +
                           " is not a multiple of the " + std::to_string(ranks_) + " ranks");
  if (config_.val_sequences < ranks_)
    return InvalidArgument("val_sequences " + std::to_string(config_.val_sequences) +
                           " is below the " + std::to_string(ranks_) + " ranks");
  local_envs_ = config_.num_envs / ranks_;
  val_first_ = static_cast<int32_t>(int64_t{config_.val_sequences} * rank_ / ranks_);
  val_count_ =
      static_cast<int32_t>(int64_t{config_.val_sequences} * (rank_ + 1) / ranks_) - val_first_;
  const model::ModelSpec spec = ModelSpecOf(config_);
  proposer_ = spec.denoiser.has_value();
  // Scheme none: the proposals are the only leaves, so they take part from the first update.
  diffusion_only_ = setting_.scheme == CandidateScheme::kNone;
  if (diffusion_only_) proposals_from_update_ = 0;
  rollout::EnvBatchOptions eo;
  eo.batch_size = local_envs_;
  eo.seed = env_seed_;
  eo.cand_features = spec.cand_features;
  env_ = std::make_unique<rollout::EnvBatch>(setting_, eo);
  const int64_t transitions = int64_t{local_envs_} * config_.horizon;
  const int32_t leaves = setting_.capacity.max_leaves();
  ReplayCapacity cap;
  cap.transitions = transitions;
  cap.boxes = transitions * setting_.capacity.max_items;
  cap.candidates = transitions * leaves;
  replay_ = std::make_unique<ReplayBuffer>(setting_.bin, cap);
  act_model_ =
      std::make_unique<PolicyModel>(spec, setting_, std::max(local_envs_, val_count_), false);
  // A2C takes the whole iteration as one minibatch.
  const int32_t max_minibatch =
      config_.algorithm == "a2c" ? static_cast<int32_t>(transitions) : config_.minibatch / ranks_;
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
  if (!config_.init_policy.empty() && options_.resume.empty())
    PACKTREE_RETURN_IF_ERROR(InitFrom(config_.init_policy));
  kernels::AdamConfig ac;
  ac.learning_rate = config_.learning_rate;
  ac.max_grad_norm = config_.max_grad_norm;
  adam_ = std::make_unique<kernels::Adam<float>>(act_model_->store().size(), ac);
  for (auto& g : chunk_grads_) g.assign(act_model_->store().size(), 0.0f);
  if (config_.warm_updates > 0 && config_.bc_coef > 0) {
    PACKTREE_ASSIGN_OR_RETURN(heuristic_, MakeHeuristic(config_.warm_heuristic, setting_));
    heuristic_ws_ = std::make_unique<Workspace>(setting_);
  }
  const int32_t max_states = std::max(local_envs_, val_count_);
  log_probs_.resize(int64_t{max_states} * leaves);
  if (proposer_) {
    const int64_t rows = int64_t{max_states} * spec.denoiser->samples;
    samples_.resize(rows * kProposalDim);
    proposal_boxes_.resize(rows);
    admit_results_.resize(rows);
    proposal_offsets_.resize(max_states + 1);
    proposal_rngs_.resize(max_states);
    slot_mask_.resize(max_states);
    decision_hbar_.resize(int64_t{max_states} * spec.dim);
    transition_hbar_.resize(transitions * spec.dim);
    hbar_stored_.assign(transitions, 0);
  }
  values_.resize(max_states);
  chosen_log_probs_.resize(local_envs_);
  last_values_.resize(local_envs_);
  actions_.resize(max_states);
  heuristic_actions_.assign(local_envs_, -1);
  advantages_.resize(transitions);
  returns_.resize(transitions);
  slot_actions_.resize(local_envs_);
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
  if (writer()) {
    if (append) PACKTREE_RETURN_IF_ERROR(RestoreLog(result.log_csv));
    log_.reset(std::fopen(result.log_csv.c_str(), append ? "a" : "w"));
    if (!log_) return IoError(result.log_csv + ": cannot open for writing");
    if (!append) std::fprintf(log_.get(), "%s\n", kTrainLogHeader);
  }
  if (config_.replay_every > 0 && config_.replay_max_transitions > 0) {
    // One file per rank on several ranks, each valid alone: its config carries the rank's
    // episode seed, so the episodes still in flight at the end replay too.
    const std::string base =
        ranks_ > 1 ? "/replay_rank" + std::to_string(rank_) : std::string("/replay");
    result.replay_file =
        options_.out_dir + base +
        (options_.resume.empty() ? std::string(".h5")
                                 : "_from_update_" + std::to_string(progress_.updates) + ".h5");
    TrainConfig file_config = config_;
    file_config.seed = env_seed_;
    PACKTREE_ASSIGN_OR_RETURN(
        replay_writer_, ReplayWriter::Open(result.replay_file, file_config.ToJson(), setting_.bin));
  }
  start_ = Clock::now();
  int stale = 0;
  Status status;
  for (;;) {
    // The stop and the wall-clock budget are decided over every rank (any rank's): the ranks
    // run the same updates.
    const double wall =
        elapsed_before_ + std::chrono::duration<double>(Clock::now() - start_).count();
    int64_t flags[] = {options_.stop && options_.stop->load() ? 1 : 0,
                       config_.minutes > 0 && wall >= 60.0 * config_.minutes ? 1 : 0};
    SumOverRanks(flags, "stop");
    if (flags[0] > 0) {
      result.interrupted = true;
      break;
    }
    if (config_.steps > 0 && progress_.env_steps >= config_.steps) break;
    if (flags[1] > 0) break;
    InjectFault();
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
    double finished[] = {0, static_cast<double>(finished_utilization_.size())};
    for (double u : finished_utilization_) finished[0] += u;
    SumOverRanks(finished, "train utilization");  // the episodes of every rank
    if (finished[1] > 0) progress_.train_utilization = finished[0] / finished[1];
    if (config_.checksum_every > 0 && progress_.updates % config_.checksum_every == 0 &&
        (status = CheckParameters(), !status.ok()))
      break;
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
    if (writer() && (status = WriteLogRow(), !status.ok())) break;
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
  if (writer()) PACKTREE_RETURN_IF_ERROR(WriteCurvePng(result.curve_png, setting_.name, curve_));
  result.last = progress_;
  return result;
}

}  // namespace internal

StatusOr<TrainResult> Train(const TrainConfig& config, const TrainOptions& options) {
  PACKTREE_RETURN_IF_ERROR(config.Validate());
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, config.ResolveSetting());
  std::unique_ptr<Communicator> single;
  Communicator* comm = options.comm;
  if (comm == nullptr) comm = (single = MakeSingleProcessCommunicator()).get();
  internal::Trainer trainer(config, setting, options, *comm);
  return trainer.Run();
}

}  // namespace packtree::train
