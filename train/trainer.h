// The actor-critic trainer: PPO (clipped surrogate, GAE, entropy bonus, clipped value loss) or
// A2C (n-step returns) over EnvBatch rollouts, minibatches drawn from the replay buffer, with an
// imitation loss toward a heuristic early in training (the paper's heuristic constraint),
// periodic greedy validation on a fixed set, best-checkpoint keeping, CSV log and PNG curve.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "core/status.h"
#include "train/config.h"
#include "train/distributed.h"

namespace packtree::train {

struct TrainProgress {
  int64_t updates = 0;
  int64_t env_steps = 0;
  double wall_seconds = 0;
  double steps_per_second = 0;
  double train_utilization = 0;  // mean over episodes finished in the last update
  double validation = -1;        // last greedy validation utilization (-1: none yet)
  double best_validation = -1;
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, bc_coef = 0;
  // The diffusion proposer (0 without one), over the last iteration: the denoiser's loss, the
  // share of samples AdmitPlacement accepts (feasibility), the share of those that are new
  // leaves (novelty), and the share of decisions that chose a proposal (0 before they join).
  double diffusion_loss = 0, proposal_feasible = 0, proposal_novel = 0, proposal_picked = 0;
  bool proposals_joined = false;
  double rollout_seconds = 0, update_seconds = 0, validation_seconds = 0;  // cumulative
  // Data-parallel runs (cumulative, this process): the wall time in the gradient reductions and
  // the gradient bytes reduced (the buffer size, once per minibatch).
  double reduce_seconds = 0;
  int64_t reduce_bytes = 0;
  // The split above covers the wall time from this second on: 0, or the resume point of a
  // checkpoint written before checkpoints kept the split.
  double split_since_seconds = 0;
};

struct TrainResult {
  TrainProgress last;
  std::string best_checkpoint;  // path of the best validation checkpoint
  std::string last_checkpoint;
  std::string log_csv, curve_png;
  std::string replay_file;  // "" when no replay file was written
  bool interrupted = false;
};

struct TrainOptions {
  std::string out_dir;                      // created if missing
  std::string resume;                       // checkpoint to resume from ("" = fresh)
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT) to save and exit cleanly
  std::function<void(const TrainProgress&)> on_progress;  // after every update
  // The ranks of a data-parallel run (docs/cluster.md); null: the single process. Every rank calls
  // Train with the same config; num_envs and minibatch are the global figures, split evenly. Rank
  // 0 alone writes the log, the curve and the checkpoints; each rank writes its replay file
  // replay_rank<R>.h5 (replay.h5 on one rank).
  Communicator* comm = nullptr;
};

StatusOr<TrainResult> Train(const TrainConfig& config, const TrainOptions& options);

}  // namespace packtree::train
