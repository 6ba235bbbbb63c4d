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
//
// With a proposer (spec.denoiser and `proposals`), one decision is two passes
// (docs/diffusion.md): the network over the packed boxes, the scheme's leaves and the item gives
// hbar; the denoiser samples spec.denoiser->samples placements from it (a generator seeded from
// the episode's policy stream, one draw per decision), each is projected (core/proposal.h) and
// offered to AdmitPlacement on a copy of the leaves; the second pass chooses among all of them.
// A chosen proposal is returned as an explicit placement.
class NetworkPolicy final : public Policy {
 public:
  // params: the spec's parameter layout for `setting` (checked). proposals: admit the
  // denoiser's placements (ignored without a denoiser).
  NetworkPolicy(const ModelSpec& spec, const Setting& setting,
                std::shared_ptr<const std::vector<float>> params, std::string name,
                bool proposals = true);
  std::string name() const override { return name_; }
  Decision Decide(const Environment& env, Rng& rng) override;
  std::unique_ptr<Policy> Clone() const override;

 private:
  ModelSpec spec_;
  Setting setting_;
  std::shared_ptr<const std::vector<float>> params_;
  std::string name_;
  bool proposals_;
  PolicyModel model_;
  BatchObservation obs_;
  std::vector<float> log_probs_, values_, samples_;
  CandidateSet leaves_;  // the scheme's leaves and the admitted proposals
};

// The generator of one decision's denoiser samples in NetworkPolicy: one draw of the episode's
// policy stream.
Rng ProposalRng(Rng& policy_rng);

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
