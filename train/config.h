// TrainConfig: every hyper-parameter of `packtree train` in one typed struct with documented
// defaults (docs/training.md). Loaded from JSON (--config FILE), overridden by --set key=value,
// and saved, resolved, with every checkpoint (its config_json).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/setting.h"
#include "core/status.h"
#include "model/model_spec.h"

namespace packtree::train {

// The model's keys (setting, overrides, setting_definition, encoder, lambda, dim, embed_hidden,
// ff_hidden, value_hidden) are model::ModelConfig's, so the trainer and every reader of a
// checkpoint parse them with one table; the rest are the trainer's.
struct TrainConfig : model::ModelConfig {
  uint64_t seed = 1;
  // Start from another run's parameters (fine-tuning): a checkpoint or committed policy (.h5)
  // whose tensors of the same name replace the fresh initialisation ("" = none). Each tensor
  // must have this network's shape, with one exception: a proposer network may start from an
  // EMS-only policy, the origin feature's row of the candidate embedding starting at zero.
  // Tensors the file lacks (the denoiser) keep their initialisation. The optimiser, counters and
  // schedule start fresh. Ignored on --resume, whose checkpoint holds the parameters.
  std::string init_policy;
  // Budget: stop at whichever comes first (0 = no limit).
  int64_t steps = 2'000'000;  // environment steps
  double minutes = 0.0;       // wall-clock minutes
  // Rollouts.
  int32_t num_envs = 64;  // episodes stepped together
  int32_t horizon = 32;   // steps per slot per iteration (num_envs * horizon transitions)
  // PPO.
  std::string algorithm = "ppo";  // "ppo" or "a2c" (n-step returns, one pass, no clipping)
  int32_t epochs = 4;
  int32_t minibatch = 256;
  double learning_rate = 3e-4;
  // Linear decay of the learning rate over environment steps: learning_rate until
  // lr_decay_begin, then linearly down to learning_rate * lr_final_fraction at lr_decay_end, and
  // that value after. lr_decay_end = 0: no decay. Steps, not wall time, so that a resumed run and
  // an uninterrupted one see the same rates.
  int64_t lr_decay_begin = 0;
  int64_t lr_decay_end = 0;
  double lr_final_fraction = 0.1;
  double gamma = 1.0;
  double gae_lambda = 0.95;
  double clip = 0.2;
  double value_clip = 0.2;
  double entropy_coef = 0.01;
  double value_coef = 0.5;
  double max_grad_norm = 0.5;
  // Heuristic constraint early in training: an imitation loss toward the heuristic's choice,
  // weight bc_coef decaying linearly to 0 over warm_updates updates (0: off).
  std::string warm_heuristic = "first-fit";
  int32_t warm_updates = 30;
  double bc_coef = 1.0;
  // The diffusion proposer's training (docs/diffusion.md; the model's diffusion_* keys size it,
  // diffusion_samples > 0 turns it on). Loss: diffusion_coef x the epsilon-prediction MSE of the
  // placements taken, each weighted by diffusion_target: "advantage" (max(0, normalised
  // advantage): better-than-expected decisions only) or "taken" (every decision, weight 1).
  // diffusion_condition: "detached" (hbar is an input, no gradient into the encoder) or "joint"
  // (the denoiser's gradient flows into the encoder too). The proposals join the candidates once
  // the heuristic warm start is over and the share of samples that AdmitPlacement accepts over an
  // iteration reaches diffusion_join (before that they are sampled and tested only).
  double diffusion_coef = 1.0;
  std::string diffusion_target = "advantage";
  std::string diffusion_condition = "detached";
  double diffusion_join = 0.25;
  // The hbar that conditions the denoiser's loss under detached: "rollout" (the first pass's,
  // kept from the rollout; no second forward in the update) or "recompute" (a forward over each
  // stored state with the current parameters: the reference twin, 1.15x the update's time).
  std::string diffusion_hbar = "rollout";
  // Validation (greedy, on a fixed set never used for testing) and checkpoints.
  int32_t val_sequences = 200;
  uint64_t val_seed = 1000003;
  int32_t val_every = 5;  // updates (PPO iterations) between validations
  int32_t patience = 0;   // validations without improvement before stopping (0: never)
  int32_t checkpoint_every = 10;
  // Replay file (out/replay.h5): every replay_every-th iteration's transitions are persisted
  // through the background HDF5 writer, up to replay_max_transitions (0: no file).
  int32_t replay_every = 1;
  int64_t replay_max_transitions = 200000;
  int32_t threads = 0;  // 0: all cores
  // Data-parallel runs over MPI (docs/cluster.md; no effect on one rank): the ranks compare a
  // checksum of their parameters every checksum_every updates (0: never), and a collective that
  // does not complete within mpi_timeout_s seconds (a rank died or hangs) aborts the job.
  int32_t checksum_every = 10;
  double mpi_timeout_s = 300.0;

  // Applies one key=value (a TrainConfig field, or "setting.<key>" for a Setting override).
  Status Apply(const std::string& key_value);
  Status Validate() const;
  // The learning rate after `env_steps` environment steps (the decay above).
  double LearningRateAt(int64_t env_steps) const;

  std::string ToJson() const;
  static StatusOr<TrainConfig> FromJson(const std::string& json_text, const std::string& origin);
  static StatusOr<TrainConfig> FromFile(const std::string& path);
};

// The network of a config that passed Validate() (aborts on an invalid one: a programmer error).
model::ModelSpec ModelSpecOf(const TrainConfig& config);

}  // namespace packtree::train
