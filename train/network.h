// The policy network as train/ and `packtree eval` use it: kernels::PolicyNetwork sized for a
// Setting and a TrainConfig, fed from rollout::BatchObservation; and NetworkPolicy, a core Policy
// that decides greedily with a trained parameter vector (checkpoints, `eval --policy FILE.h5`).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"
#include "kernels/parameter_store.h"
#include "kernels/policy.h"
#include "rollout/observation.h"
#include "train/config.h"

namespace packtree::train {

class PolicyModel {
 public:
  // max_states: states per Forward; with_backward sizes the attention buffers for training.
  PolicyModel(const TrainConfig& config, const Setting& setting, int32_t max_states,
              bool with_backward);

  kernels::ParameterStore<float>& store() { return store_; }
  const kernels::ParameterStore<float>& store() const { return store_; }
  kernels::PolicyNetwork<float>& net() { return *net_; }
  int32_t max_states() const { return max_states_; }

  // log_probs (obs.num_candidates), values (obs.num_states).
  void Forward(const float* params, const rollout::BatchObservation& obs, float* log_probs,
               float* values, bool keep_for_backward);
  void Backward(const float* params, float* grads, const float* dlog_probs, const float* dvalues);

  std::vector<std::string> ParamNames() const;
  std::vector<int32_t> ParamRows() const;
  std::vector<int32_t> ParamCols() const;

 private:
  kernels::ParameterStore<float> store_;
  std::unique_ptr<kernels::PolicyNetwork<float>> net_;
  kernels::PolicyBatch<float> batch_;
  int32_t max_states_;
};

// Greedy decisions with fixed parameters. Clone() shares the parameters.
class NetworkPolicy final : public Policy {
 public:
  NetworkPolicy(const TrainConfig& config, const Setting& setting,
                std::shared_ptr<const std::vector<float>> params, std::string name);
  std::string name() const override { return name_; }
  Decision Decide(const Environment& env, Rng& rng) override;
  std::unique_ptr<Policy> Clone() const override;

 private:
  TrainConfig config_;
  Setting setting_;
  std::shared_ptr<const std::vector<float>> params_;
  std::string name_;
  PolicyModel model_;
  rollout::BatchObservation obs_;
  std::vector<float> log_probs_, values_;
};

// Loads a checkpoint written by `packtree train` as a greedy policy for `setting`. If `notes` is
// given, it receives one line per way `setting` differs from the one the checkpoint was trained
// on (the setting's name, the candidate cap): legal, but worth telling the user.
StatusOr<std::unique_ptr<Policy>> LoadNetworkPolicy(const std::string& path, const Setting& setting,
                                                    std::vector<std::string>* notes = nullptr);

}  // namespace packtree::train
