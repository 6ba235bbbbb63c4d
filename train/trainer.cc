#include "train/trainer.h"

#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/formats.h"
#include "core/heuristics.h"
#include "kernels/losses.h"
#include "kernels/optimizer.h"
#include "kernels/random.h"
#include "rollout/env_batch.h"
#include "train/checkpoint.h"
#include "train/network.h"
#include "train/plot.h"
#include "train/replay_buffer.h"
#include "train/replay_io.h"

namespace packtree::train {

namespace {

using Clock = std::chrono::steady_clock;

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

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

// Index of the candidate drawn from a log-softmax row (n >= 1) with a uniform u in [0, 1).
int32_t SampleRow(const float* log_probs, int32_t n, double u) {
  double acc = 0;
  for (int32_t i = 0; i < n; ++i) {
    acc += std::exp(static_cast<double>(log_probs[i]));
    if (u < acc) return i;
  }
  return n - 1;
}

int32_t ArgMax(const float* v, int32_t n) {
  return static_cast<int32_t>(std::max_element(v, v + n) - v);
}

class Trainer {
 public:
  Trainer(const TrainConfig& c, const Setting& s, const TrainOptions& o)
      : config_(c), setting_(s), options_(o), rng_(c.seed, 0x7a11) {}

  StatusOr<TrainResult> Run();

 private:
  StatusOr<TrainResult> RunInArena();
  Status Setup();
  Status Rollout();
  void ComputeAdvantages();
  void Update();
  StatusOr<double> Validate();
  Status SaveTo(const std::string& path);
  Status Resume(const std::string& path);
  // On a resume: keeps the rows of `path` up to the resumed update (a run stopped after its last
  // checkpoint logged rows that will be redone), rewrites the file with them, and rebuilds the
  // curve and the last validation from them, so the log and the PNG cover the whole run.
  Status RestoreLog(const std::string& path);
  Status WriteLogRow();

  TrainConfig config_;
  Setting setting_;
  TrainOptions options_;
  Rng rng_;
  int threads_ = 1;
  // All parallel work of the run (rollout, gathers, gradients) runs in this arena, so the thread
  // count is the trainer's own, not a process-wide limit.
  std::unique_ptr<tbb::task_arena> arena_;
  std::unique_ptr<rollout::EnvBatch> env_;
  std::unique_ptr<ReplayBuffer> replay_;
  std::unique_ptr<PolicyModel> act_model_;
  std::vector<std::unique_ptr<PolicyModel>> learn_models_;
  std::vector<rollout::BatchObservation> learn_obs_;
  std::unique_ptr<kernels::Adam<float>> adam_;
  std::unique_ptr<Policy> heuristic_;
  std::unique_ptr<Workspace> heuristic_ws_;
  std::vector<float> log_probs_, values_, chosen_log_probs_, last_values_;
  std::vector<int32_t> actions_, heuristic_actions_;
  std::vector<float> advantages_, returns_;
  std::vector<std::vector<int32_t>> slot_actions_;  // actions of each slot's current episode
  TrainProgress progress_;
  std::vector<double> finished_utilization_;
  int64_t episodes_ = 0;
  Clock::time_point start_;
  double elapsed_before_ = 0;  // wall seconds of the run before a resume
  std::unique_ptr<std::FILE, FileCloser> log_;
  std::unique_ptr<ReplayWriter> replay_writer_;
  int64_t replay_persisted_ = 0;
  std::vector<CurvePoint> curve_;
};

Status Trainer::Setup() {
  rollout::EnvBatchOptions eo;
  eo.batch_size = config_.num_envs;
  eo.seed = config_.seed;
  env_ = std::make_unique<rollout::EnvBatch>(setting_, eo);
  const int64_t transitions = int64_t{config_.num_envs} * config_.horizon;
  ReplayCapacity cap;
  cap.transitions = transitions;
  cap.boxes = transitions * setting_.capacity.max_items;
  cap.candidates = transitions * setting_.capacity.max_candidates;
  replay_ = std::make_unique<ReplayBuffer>(setting_.bin, cap);
  act_model_ = std::make_unique<PolicyModel>(
      config_, setting_, std::max(config_.num_envs, config_.val_sequences), false);
  const int32_t part = (config_.minibatch + threads_ - 1) / threads_;
  for (int i = 0; i < threads_; ++i) {
    learn_models_.push_back(std::make_unique<PolicyModel>(config_, setting_, part, true));
    learn_obs_.emplace_back();
    rollout::AllocateObservation(part, setting_.capacity.max_items,
                                 setting_.capacity.max_candidates, &learn_obs_.back());
  }
  kernels::Rng init_rng(config_.seed);
  act_model_->net().Init(init_rng, act_model_->store().data());
  kernels::AdamConfig ac;
  ac.learning_rate = config_.learning_rate;
  ac.max_grad_norm = config_.max_grad_norm;
  adam_ = std::make_unique<kernels::Adam<float>>(act_model_->store().size(), ac);
  if (config_.warm_updates > 0 && config_.bc_coef > 0) {
    PACKTREE_ASSIGN_OR_RETURN(heuristic_, MakeHeuristic(config_.warm_heuristic, setting_));
    heuristic_ws_ = std::make_unique<Workspace>(setting_);
  }
  const int32_t max_c =
      std::max(config_.num_envs, config_.val_sequences) * setting_.capacity.max_candidates;
  log_probs_.resize(max_c);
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

Status Trainer::Rollout() {
  const int32_t n = config_.num_envs;
  const bool bc = heuristic_ && progress_.updates < config_.warm_updates;
  replay_->Clear();
  for (int32_t t = 0; t < config_.horizon; ++t) {
    const rollout::BatchObservation& obs = env_->observation();
    act_model_->Forward(act_model_->store().data(), obs, log_probs_.data(), values_.data(), false);
    for (int32_t b = 0; b < n; ++b) {
      const int32_t c0 = obs.cand_offsets[b], nc = obs.cand_offsets[b + 1] - c0;
      actions_[b] = SampleRow(log_probs_.data() + c0, nc, rng_.NextDouble());
      chosen_log_probs_[b] = log_probs_[c0 + actions_[b]];
      heuristic_actions_[b] = -1;
      if (bc) {
        const Environment& env = env_->BindWorkspace(b, heuristic_ws_.get());
        Rng hr(config_.seed + static_cast<uint64_t>(env_->episode_id(b)), env.item_index());
        const Decision d = heuristic_->Decide(env, hr);
        int32_t a = d.candidate;
        if (a < 0)
          for (int32_t i = 0; i < nc && a < 0; ++i)
            if (env.candidates().placement(i) == d.placement) a = i;
        heuristic_actions_[b] = a;
      }
      slot_actions_[b].push_back(actions_[b]);
    }
    // The append runs inside the step's parallel loop (ReplayBuffer::AppendAndStep).
    PACKTREE_RETURN_IF_ERROR(replay_
                                 ->AppendAndStep(*env_, actions_.data(), values_.data(),
                                                 chosen_log_probs_.data(),
                                                 heuristic_actions_.data())
                                 .status());
    for (int32_t b = 0; b < n; ++b)
      if (env_->dones()[b]) slot_actions_[b].clear();
    for (const auto& f : env_->TakeFinished()) {
      finished_utilization_.push_back(f.utilization);
      replay_->AddEpisode(
          {f.episode_id, config_.seed, f.utilization, f.num_packed, f.episode_return});
      ++episodes_;
    }
  }
  // Bootstrap values of the states after the horizon.
  act_model_->Forward(act_model_->store().data(), env_->observation(), log_probs_.data(),
                      last_values_.data(), false);
  progress_.env_steps += int64_t{n} * config_.horizon;
  return Status::Ok();
}

void Trainer::ComputeAdvantages() {
  const int32_t n = config_.num_envs, T = config_.horizon;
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
  // Normalise the advantages over the iteration.
  const int64_t m = int64_t{n} * T;
  double mean = 0, var = 0;
  for (int64_t i = 0; i < m; ++i) mean += advantages_[i];
  mean /= m;
  for (int64_t i = 0; i < m; ++i) var += (advantages_[i] - mean) * (advantages_[i] - mean);
  const double inv = 1.0 / (std::sqrt(var / m) + 1e-8);
  for (int64_t i = 0; i < m; ++i)
    advantages_[i] = static_cast<float>((advantages_[i] - mean) * inv);
}

void Trainer::Update() {
  const bool a2c = config_.algorithm == "a2c";
  const int epochs = a2c ? 1 : config_.epochs;
  const int32_t mb = a2c ? static_cast<int32_t>(replay_->size()) : config_.minibatch;
  const double bc_coef =
      heuristic_ && progress_.updates < config_.warm_updates
          ? config_.bc_coef * (1.0 - static_cast<double>(progress_.updates) / config_.warm_updates)
          : 0.0;
  adam_->set_learning_rate(config_.LearningRateAt(progress_.env_steps));
  kernels::PpoConfig ppo;
  ppo.clip = a2c ? 1e9 : config_.clip;
  ppo.entropy_coef = config_.entropy_coef;
  float* params = act_model_->store().data();
  float* grads = act_model_->store().grad();
  const int64_t np = act_model_->store().size();
  double sum_pl = 0, sum_vl = 0, sum_ent = 0, sum_kl = 0;
  int64_t count = 0;
  struct PartStats {
    double pl = 0, vl = 0, ent = 0, kl = 0;
  };
  std::vector<PartStats> part_stats(threads_);
  for (int epoch = 0; epoch < epochs; ++epoch) {
    const auto batches = replay_->ShuffledMinibatches(mb, rng_);
    for (const auto& batch : batches) {
      // A2C's single batch may exceed the per-thread capacity: process it in chunks.
      const int32_t total = static_cast<int32_t>(batch.size());
      const int32_t cap = learn_models_[0]->max_states();
      const int32_t chunks = (total + cap - 1) / cap;
      const int32_t per = (total + chunks - 1) / chunks;
      for (auto& m : learn_models_) m->store().ZeroGrad();
      std::fill(part_stats.begin(), part_stats.end(), PartStats{});
      tbb::parallel_for(0, threads_, [&](int worker) {
        PolicyModel& model = *learn_models_[worker];
        rollout::BatchObservation& obs = learn_obs_[worker];
        std::vector<float> lp, v, dlp, dv, old_lp, adv, ret, old_v;
        std::vector<int32_t> act;
        for (int32_t c0 = worker * per; c0 < total; c0 += threads_ * per) {
          const int32_t k = std::min(per, total - c0);
          const int64_t* idx = batch.data() + c0;
          replay_->Gather(idx, k, &obs);
          lp.resize(obs.num_candidates);
          dlp.resize(obs.num_candidates);
          v.resize(k);
          dv.resize(k);
          act.resize(k);
          old_lp.resize(k);
          adv.resize(k);
          ret.resize(k);
          old_v.resize(k);
          for (int32_t i = 0; i < k; ++i) {
            act[i] = replay_->action()[idx[i]];
            old_lp[i] = replay_->log_prob()[idx[i]];
            adv[i] = advantages_[idx[i]];
            ret[i] = returns_[idx[i]];
            old_v[i] = replay_->value()[idx[i]];
          }
          model.Forward(params, obs, lp.data(), v.data(), true);
          const kernels::PpoStats st =
              kernels::PpoLoss(k, obs.cand_offsets.data(), lp.data(), nullptr, act.data(),
                               old_lp.data(), adv.data(), ppo, dlp.data());
          const double vl = kernels::ValueLoss(
              k, v.data(), ret.data(), a2c ? nullptr : old_v.data(), config_.value_clip, dv.data());
          // Losses are means over the chunk; scale to a mean over the whole minibatch.
          const float w = static_cast<float>(k) / total;
          for (float& x : dlp) x *= w;
          for (float& x : dv) x *= static_cast<float>(w * config_.value_coef);
          if (bc_coef > 0) {
            for (int32_t i = 0; i < k; ++i) {
              const int32_t h = replay_->heuristic_action()[idx[i]];
              if (h >= 0) dlp[obs.cand_offsets[i] + h] -= static_cast<float>(bc_coef / total);
            }
          }
          model.Backward(params, model.store().grad(), dlp.data(), dv.data());
          PartStats& ps = part_stats[worker];
          ps.pl += st.policy_loss * k;
          ps.vl += vl * k;
          ps.ent += st.entropy * k;
          ps.kl += st.approx_kl * k;
        }
      });
      std::fill(grads, grads + np, 0.0f);
      for (auto& m : learn_models_) {
        const float* g = m->store().grad();
        for (int64_t i = 0; i < np; ++i) grads[i] += g[i];
      }
      adam_->Step(params, grads);
      for (const auto& ps : part_stats) {
        sum_pl += ps.pl;
        sum_vl += ps.vl;
        sum_ent += ps.ent;
        sum_kl += ps.kl;
      }
      count += total;
    }
  }
  progress_.policy_loss = sum_pl / count;
  progress_.value_loss = sum_vl / count;
  progress_.entropy = sum_ent / count;
  progress_.approx_kl = sum_kl / count;
  progress_.bc_coef = bc_coef;
  ++progress_.updates;
}

StatusOr<double> Trainer::Validate() {
  const int32_t v = config_.val_sequences;
  rollout::EnvBatchOptions eo;
  eo.batch_size = v;
  eo.seed = config_.val_seed;
  rollout::EnvBatch val(setting_, eo);
  PACKTREE_RETURN_IF_ERROR(val.Reset());
  std::vector<double> uti(v, -1.0);
  int32_t remaining = v;
  while (remaining > 0) {
    const rollout::BatchObservation& obs = val.observation();
    act_model_->Forward(act_model_->store().data(), obs, log_probs_.data(), values_.data(), false);
    for (int32_t b = 0; b < v; ++b)
      actions_[b] = ArgMax(log_probs_.data() + obs.cand_offsets[b],
                           obs.cand_offsets[b + 1] - obs.cand_offsets[b]);
    PACKTREE_RETURN_IF_ERROR(val.Step(actions_.data()));
    for (const auto& f : val.TakeFinished())
      if (f.episode_id < v && uti[f.episode_id] < 0) {
        uti[f.episode_id] = f.utilization;
        --remaining;
      }
  }
  double mean = 0;
  for (double u : uti) mean += u;
  return mean / v;
}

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
  c.episodes = episodes_;
  c.best_validation = progress_.best_validation;
  uint64_t s[4];
  rng_.GetState(s);
  c.rng_state.assign(s, s + 4);
  // Slots: the episode count k of each and the actions of its current episode, so a resume
  // rebuilds every in-flight episode exactly; then the wall time and its split.
  const int32_t n = config_.num_envs;
  for (int32_t b = 0; b < n; ++b) c.slot_episodes.push_back((env_->episode_id(b) - b) / n);
  c.slot_actions = slot_actions_;
  const auto ms = [](double seconds) { return static_cast<int64_t>(seconds * 1000.0); };
  c.wall_ms = ms(progress_.wall_seconds);
  c.rollout_ms = ms(progress_.rollout_seconds);
  c.update_ms = ms(progress_.update_seconds);
  c.validation_ms = ms(progress_.validation_seconds);
  c.split_since_ms = ms(progress_.split_since_seconds);
  return SaveCheckpoint(path, c);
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
  episodes_ = c.episodes;
  if (c.rng_state.size() != 4) return DataLoss(path + ": generator state missing");
  rng_.SetState(c.rng_state.data());
  const int32_t n = config_.num_envs;
  if (c.slot_episodes.empty())
    return InvalidArgument(path + ": holds no rollout state (not written by packtree train)");
  if (c.slot_episodes.size() != static_cast<size_t>(n))
    return InvalidArgument(path + ": written with num_envs " +
                           std::to_string(c.slot_episodes.size()) + ", the config asks for " +
                           std::to_string(n));
  slot_actions_ = c.slot_actions;
  elapsed_before_ = c.wall_ms / 1000.0;
  // A resume that is already past its budget runs no update; it reports the checkpoint's state.
  progress_.wall_seconds = elapsed_before_;
  progress_.steps_per_second = progress_.env_steps / std::max(1e-9, elapsed_before_);
  progress_.rollout_seconds = c.rollout_ms / 1000.0;
  progress_.update_seconds = c.update_ms / 1000.0;
  progress_.validation_seconds = c.validation_ms / 1000.0;
  progress_.split_since_seconds = c.split_since_ms / 1000.0;
  return env_->Restore(c.slot_episodes, slot_actions_);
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
  std::fprintf(log, "%lld,%lld,%.3f,%.1f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f\n",
               static_cast<long long>(p.updates), static_cast<long long>(p.env_steps),
               p.wall_seconds, p.steps_per_second, p.train_utilization, p.validation,
               p.best_validation, p.policy_loss, p.value_loss, p.entropy, p.approx_kl, p.bc_coef);
  if (std::ferror(log) || std::fflush(log) != 0)
    return IoError(options_.out_dir + "/train_log.csv: cannot write (disk full?)");
  return Status::Ok();
}

StatusOr<TrainResult> Trainer::Run() {
  // The run's own arena: every parallel_for below (EnvBatch, the replay buffer's gathers, the
  // update) is called from inside execute() and so runs on at most threads_ threads, without a
  // process-wide tbb::global_control that would also limit the caller's other work.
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

}  // namespace

StatusOr<TrainResult> Train(const TrainConfig& config, const TrainOptions& options) {
  PACKTREE_RETURN_IF_ERROR(config.Validate());
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, config.ResolveSetting());
  Trainer trainer(config, setting, options);
  return trainer.Run();
}

}  // namespace packtree::train
