#include "train/trainer.h"

#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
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
#include "model/checkpoint.h"
#include "model/policy_model.h"
#include "rollout/env_batch.h"
#include "train/plot.h"
#include "train/replay_buffer.h"
#include "train/replay_io.h"

namespace packtree::train {

using model::Checkpoint;
using model::LoadCheckpoint;
using model::PolicyModel;
using model::SaveCheckpoint;

namespace {

using Clock = std::chrono::steady_clock;

// Transitions per gradient chunk. Each minibatch is cut at fixed positions into chunks of this
// many transitions (the last may be shorter), chunk c holding minibatch positions [c * kGradChunk,
// (c + 1) * kGradChunk); every chunk's gradient goes into its own buffer, and the buffers are
// summed in a fixed pairwise tree over the chunk ids (ReduceChunks). Which thread computes a
// chunk, and how many threads there are, therefore cannot change a bit of the result; chunks are
// also the unit a distributed run would spread over ranks (fixed global chunk ids). A constant,
// never derived from the thread count: 64 keeps two threads busy on a 128-transition minibatch
// and each chunk's matrices large enough for the kernels (docs/training.md).
constexpr int32_t kGradChunk = 64;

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
  // The loss gradient of minibatch positions [c0, c0 + k) of `batch` (total transitions) into
  // chunk_grads_[chunk] (zeroed first), with its loss statistics, on lane `lane`'s model.
  void ChunkGradient(int lane, int32_t chunk, const std::vector<int64_t>& batch, int32_t c0,
                     int32_t k, double bc_coef, const kernels::PpoConfig& ppo);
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
  // One lane per thread: a model (activations) and an observation buffer, each sized for one
  // chunk. A lane computes chunks one after another; the chunk, not the lane, owns the result.
  struct Lane {
    std::unique_ptr<PolicyModel> model;
    model::BatchObservation obs;
    std::vector<float> lp, v, dlp, dv, old_lp, adv, ret, old_v;
    std::vector<int32_t> act;
  };
  std::vector<Lane> lanes_;
  struct ChunkStats {
    double pl = 0, vl = 0, ent = 0, kl = 0;
  };
  std::vector<std::vector<float>> chunk_grads_;  // (chunks per minibatch) x num_params
  std::vector<ChunkStats> chunk_stats_;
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
  const model::ModelSpec spec = ModelSpecOf(config_);
  act_model_ = std::make_unique<PolicyModel>(
      spec, setting_, std::max(config_.num_envs, config_.val_sequences), false);
  // A2C takes the whole iteration as one minibatch.
  const int32_t max_minibatch =
      config_.algorithm == "a2c" ? static_cast<int32_t>(transitions) : config_.minibatch;
  const int32_t chunk_states = std::min(kGradChunk, max_minibatch);
  lanes_.resize(threads_);
  for (Lane& lane : lanes_) {
    lane.model = std::make_unique<PolicyModel>(spec, setting_, chunk_states, true);
    model::AllocateObservation(chunk_states, setting_.capacity.max_items,
                               setting_.capacity.max_candidates, &lane.obs);
  }
  const int32_t max_chunks = (max_minibatch + kGradChunk - 1) / kGradChunk;
  chunk_grads_.resize(max_chunks);
  chunk_stats_.resize(max_chunks);
  kernels::Rng init_rng(config_.seed);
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
    const model::BatchObservation& obs = env_->observation();
    act_model_->Forward(act_model_->store().data(), obs, log_probs_.data(), values_.data(), false);
    for (int32_t b = 0; b < n; ++b) {
      const int32_t c0 = obs.cand_offsets[b], nc = obs.cand_offsets[b + 1] - c0;
      actions_[b] = SampleRow(log_probs_.data() + c0, nc, rng_.NextDouble());
      chosen_log_probs_[b] = log_probs_[c0 + actions_[b]];
      heuristic_actions_[b] = -1;
      if (bc) {
        const Environment& env = env_->BindWorkspace(b, heuristic_ws_.get());
        Rng hr(config_.seed + static_cast<uint64_t>(env_->episode_id(b)), env.item_index());
        // A heuristic placement outside the candidates gives this step no imitation label (-1).
        const StatusOr<int32_t> a =
            CandidateIndex(heuristic_->Decide(env, hr), env.candidates(), heuristic_->name());
        heuristic_actions_[b] = a.ok() ? *a : -1;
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

void Trainer::ChunkGradient(int lane_id, int32_t chunk, const std::vector<int64_t>& batch,
                            int32_t c0, int32_t k, double bc_coef, const kernels::PpoConfig& ppo) {
  const bool a2c = config_.algorithm == "a2c";
  const int32_t total = static_cast<int32_t>(batch.size());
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
  chunk_stats_[chunk] = {st.policy_loss * k, vl * k, st.entropy * k, st.approx_kl * k};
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
  double sum_pl = 0, sum_vl = 0, sum_ent = 0, sum_kl = 0;
  int64_t count = 0;
  for (int epoch = 0; epoch < epochs; ++epoch) {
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
      adam_->Step(params, chunk_grads_[0].data());
      for (int32_t c = 0; c < chunks; ++c) {
        sum_pl += chunk_stats_[c].pl;
        sum_vl += chunk_stats_[c].vl;
        sum_ent += chunk_stats_[c].ent;
        sum_kl += chunk_stats_[c].kl;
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
    const model::BatchObservation& obs = val.observation();
    act_model_->Forward(act_model_->store().data(), obs, log_probs_.data(), values_.data(), false);
    for (int32_t b = 0; b < v; ++b)
      actions_[b] = model::GreedyCandidate(log_probs_.data() + obs.cand_offsets[b],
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

}  // namespace

StatusOr<TrainResult> Train(const TrainConfig& config, const TrainOptions& options) {
  PACKTREE_RETURN_IF_ERROR(config.Validate());
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, config.ResolveSetting());
  Trainer trainer(config, setting, options);
  return trainer.Run();
}

}  // namespace packtree::train
