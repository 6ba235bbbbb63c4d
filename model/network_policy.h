// NetworkPolicy: a core Policy that decides greedily with a trained parameter vector
// (`packtree eval --policy FILE.h5`, the trainer's checkpoints as policies, the coming deploy
// runtime), and LoadNetworkPolicy, which builds one from a checkpoint without the trainer.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"
#include "core/setting.h"
#include "core/status.h"
#include "model/model_spec.h"
#include "model/observation.h"
#include "model/policy_model.h"

namespace packtree::model {

// Greedy decisions with fixed parameters. Clone() shares the parameters.
class NetworkPolicy final : public Policy {
 public:
  // params: the spec's parameter layout for `setting` (checked).
  NetworkPolicy(const ModelSpec& spec, const Setting& setting,
                std::shared_ptr<const std::vector<float>> params, std::string name);
  std::string name() const override { return name_; }
  Decision Decide(const Environment& env, Rng& rng) override;
  std::unique_ptr<Policy> Clone() const override;

 private:
  ModelSpec spec_;
  Setting setting_;
  std::shared_ptr<const std::vector<float>> params_;
  std::string name_;
  PolicyModel model_;
  BatchObservation obs_;
  std::vector<float> log_probs_, values_;
};

// Loads a checkpoint written by `packtree train` as a greedy policy for `setting`. Errors name
// the file (and the config field, for a config the model cannot build). If `notes` is given, it
// receives one line per way `setting` differs from the one the checkpoint was trained on (the
// setting's name or definition, the candidate cap): legal, but worth telling the user.
StatusOr<std::unique_ptr<Policy>> LoadNetworkPolicy(const std::string& path, const Setting& setting,
                                                    std::vector<std::string>* notes = nullptr);

// The notes of LoadNetworkPolicy for a checkpoint at `path` trained with `config`, run on
// `setting`.
std::vector<std::string> TrainingSettingNotes(const std::string& path, const ModelConfig& config,
                                              const Setting& setting);

}  // namespace packtree::model
