// The trainer's class, shared by its units (train/trainer.h is the public interface):
//   trainer.cc         set-up, the run loop inside the trainer's own task arena, Train()
//   trainer_rollout.cc rollouts into the replay buffer, GAE advantages, greedy validation
//   trainer_update.cc  the PPO / A2C update: fixed gradient chunks and their fixed-order sum
//   trainer_state.cc   checkpoints (save, resume) and the training log
//   trainer_diffusion.cc the diffusion proposer: sampling, projection and admission of proposals
//                      for a batch, and the denoiser's loss gradient
//   distributed_trainer.cc the data-parallel parts: sums over the ranks, checksum, fault hooks
#pragma once

#include <oneapi/tbb/task_arena.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/heuristics.h"
#include "core/random.h"
#include "kernels/losses.h"
#include "kernels/optimizer.h"
#include "model/checkpoint.h"
#include "model/policy_model.h"
#include "rollout/env_batch.h"
#include "train/plot.h"
#include "train/replay_buffer.h"
#include "train/replay_io.h"
#include "train/trainer.h"

namespace packtree::train::internal {

using model::Checkpoint;
using model::LoadCheckpoint;
using model::PolicyModel;
using model::SaveCheckpoint;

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

// Streams of the run seed: the trainer's own generator (minibatch shuffles, sampled actions) and
// the parameter initialisation.
constexpr uint64_t kTrainerStream = 0x7a11;
constexpr uint64_t kInitStream = 0x1417;
// The denoiser's training noise: one generator per (run seed, update, epoch, transition).
constexpr uint64_t kDiffusionNoiseStream = 0xd1ff;
// Rank r > 0 of a data-parallel run: its trainer stream is kTrainerStream + r * kRankStreamStep
// and its episodes are seeded RankSeed(seed, r) (rank 0 keeps the run's seed and stream, so one
// rank is exactly the single process).
constexpr uint64_t kRankStreamStep = uint64_t{1} << 32;
constexpr uint64_t kRankSeedStream = 0x4a4e;
inline uint64_t RankSeed(uint64_t seed, int rank) {
  return rank == 0 ? seed : Rng(seed, kRankSeedStream + static_cast<uint64_t>(rank)).NextU64();
}

// Counts of one iteration's proposals (the log's proposal columns).
struct ProposalCounts {
  int64_t sampled = 0;    // samples drawn
  int64_t feasible = 0;   // accepted by AdmitPlacement (admitted or already a scheme leaf)
  int64_t novel = 0;      // admitted: feasible and not a scheme leaf
  int64_t decisions = 0;  // decisions taken while proposals were candidates
  int64_t picked = 0;     // of those, decisions that chose a proposal
};

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

class Trainer {
  struct Lane;

 public:
  Trainer(const TrainConfig& c, const Setting& s, const TrainOptions& o, Communicator& comm)
      : config_(c),
        setting_(s),
        options_(o),
        comm_(comm),
        rank_(comm.rank()),
        ranks_(comm.size()),
        env_seed_(RankSeed(c.seed, comm.rank())),
        rng_(c.seed, kTrainerStream + static_cast<uint64_t>(comm.rank()) * kRankStreamStep) {}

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
  // One decision's network passes over env's observation into log_probs_ and values_: the first
  // pass; with the proposer, its proposals (admitted once joined; before that tested only, and
  // only when test_when_closed) and the second pass over all leaves.
  // Scheme none: slots whose item got no leaf end their episode, are reset and propose again
  // (their first item); with `rollout`, each such end marks the slot's last stored step done and
  // records the episode (RecordFinished).
  Status DecisionPasses(rollout::EnvBatch& env, uint64_t seed, bool test_when_closed,
                        ProposalCounts* counts, bool rollout = false);
  // The episodes env_ finished since the last call: the log's utilizations and the replay's
  // episode records.
  void RecordFinished();
  // Samples the denoiser on act_model_'s last Forward (over env's observation), projects every
  // sample and offers it to env's slots (dry_run: tested only), counting into `counts`; the
  // generator of slot b is seeded from (seed, its episode id, its item index).
  // One network pass over obs on the lanes' models, in fixed chunks of decision_chunk_ states
  // whatever the thread count (each state's results are the bits of a whole-batch Forward:
  // tests/model/policy_model_test.cc): log_probs_ and `values`; with `rngs` ((B) generators),
  // each state's denoiser samples into samples_. mask (optional, (B)): chunks without a masked
  // state are skipped (their rows keep what they held).
  void DecisionForward(const model::BatchObservation& obs, float* values, Rng* rngs = nullptr,
                       const uint8_t* mask = nullptr);
  // Seeds slot b's proposal generator from (seed, its episode id, its item index).
  void SeedProposalRngs(const rollout::EnvBatch& env, uint64_t seed);
  // Projects the samples_ of the last DecisionForward and offers them to env's slots (dry_run:
  // tested only), counting into `counts`. mask (optional, (B)): only the slots with mask[b].
  Status Propose(rollout::EnvBatch& env, bool dry_run, ProposalCounts* counts,
                 const uint8_t* mask = nullptr);
  // The denoiser's loss gradient on minibatch positions idx[0..k) into `grads` (accumulate),
  // scaled for a minibatch of `total`; returns the chunk's weighted loss sum.
  double DenoiserGradient(Lane& lane, const int64_t* idx, int32_t k, int32_t total, float* grads);
  Status SaveTo(const std::string& path);
  Status Resume(const std::string& path);
  // config_.init_policy's tensors into the fresh parameters (TrainConfig::init_policy).
  Status InitFrom(const std::string& path);
  // On a resume: keeps the rows of `path` up to the resumed update (a run stopped after its last
  // checkpoint logged rows that will be redone), rewrites the file with them, and rebuilds the
  // curve and the last validation from them, so the log and the PNG cover the whole run.
  Status RestoreLog(const std::string& path);
  Status WriteLogRow();
  // The data-parallel parts (no-ops on one rank): the figures summed over the ranks, the
  // parameter checksum, and the test-only fault injection (docs/cluster.md).
  void SumOverRanks(std::span<double> values, const char* what);
  void SumOverRanks(std::span<int64_t> values, const char* what);
  Status CheckParameters();
  // Rank 0's checkpoint `c` gets every rank's rollout state (slots, generators, episode count).
  Status GatherRankState(Checkpoint* c);
  void InjectFault();
  // A transport failure inside a step that cannot return a Status: prints it, ends every rank.
  [[noreturn]] void Fatal(const Status& status);
  // Rank 0 writes (log, curve, checkpoints); the others skip those steps.
  bool writer() const { return rank_ == 0; }

  TrainConfig config_;
  Setting setting_;
  TrainOptions options_;
  Communicator& comm_;
  const int rank_, ranks_;
  const uint64_t env_seed_;                // this rank's episode seed (RankSeed)
  int32_t local_envs_ = 0;                 // num_envs / ranks
  int32_t val_first_ = 0, val_count_ = 0;  // this rank's validation episodes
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
  struct Lane {  // declared above
    std::unique_ptr<PolicyModel> model;
    model::BatchObservation obs;
    std::vector<float> lp, v, dlp, dv, old_lp, adv, ret, old_v;
    std::vector<int32_t> act;
    // The denoiser's: the conditioning observation (scheme leaves only), targets and scratch.
    model::BatchObservation cond_obs;
    std::vector<float> x0, noise, xt, eps, deps, dhbar, zero_lp, zero_v, hbar;
    std::vector<int32_t> t;
    std::vector<int64_t> recompute;  // chunk rows whose hbar the update computes again
  };
  std::vector<Lane> lanes_;
  struct ChunkStats {
    double pl = 0, vl = 0, ent = 0, kl = 0, dl = 0;
  };
  // The diffusion proposer (null spec().denoiser: off).
  bool proposer_ = false;
  int64_t proposals_from_update_ = -1;  // the update after which proposals joined (-1: not yet)
  bool proposals_open() const { return proposals_from_update_ >= 0; }
  // Scheme none (the diffusion-only arm): the episode end follows the admission
  // (EnvBatch::EndWithoutLeaves), a slot that ends there is reset and proposes again, and the
  // rollout resolves its last decision before the bootstrap (decision_ready_: the next rollout
  // starts from those leaves; a checkpoint stores them, docs/diffusion.md).
  bool diffusion_only_ = false;
  bool decision_ready_ = false;
  std::vector<uint8_t> slot_mask_;  // (B) slots that ended at an admission
  int32_t decision_chunk_ = 16;     // states per chunk of DecisionForward
  int64_t last_step_first_ = -1;    // replay index of the last step's slot 0 (-1: none yet)
  int32_t epoch_ = 0;               // the update's epoch (the denoiser's noise stream)
  ProposalCounts proposal_counts_;
  std::vector<float> samples_;
  // The first pass's hbar of each state of the last DecisionForward with sampling (states x dim),
  // and of each stored transition (transitions x dim, the rollout's; hbar_stored_[i] = 0 for the
  // decision a rollout inherits from the previous one, whose first pass ran before that update).
  // Under diffusion_condition=detached the denoiser's loss conditions on these instead of a second
  // forward over the stored state (docs/diffusion.md, "Conditioning").
  std::vector<float> decision_hbar_, transition_hbar_;
  std::vector<uint8_t> hbar_stored_;
  std::vector<Box3> proposal_boxes_;
  std::vector<int32_t> proposal_offsets_;
  std::vector<AdmitResult> admit_results_;
  std::vector<Rng> proposal_rngs_;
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

}  // namespace packtree::train::internal
