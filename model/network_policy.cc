#include "model/network_policy.h"

#include <algorithm>
#include <utility>

#include "core/proposal.h"
#include "model/checkpoint.h"

namespace packtree::model {

namespace {

// The policy's own copy of the setting: room for the proposals beside the scheme's leaves.
Setting WithProposalRoom(Setting s, const ModelSpec& spec) {
  if (spec.denoiser) ReserveProposalRoom(spec.denoiser->samples, &s);
  return s;
}

}  // namespace

Rng ProposalRng(Rng& policy_rng) { return Rng(policy_rng.NextU64(), kProposalStream); }

NetworkPolicy::NetworkPolicy(const ModelSpec& spec, const Setting& setting,
                             std::shared_ptr<const std::vector<float>> params, std::string name,
                             bool proposals)
    : spec_(spec),
      setting_(WithProposalRoom(setting, spec)),
      params_(std::move(params)),
      name_(std::move(name)),
      proposals_(proposals && spec.denoiser.has_value()),
      model_(spec_, setting_, 1, false),
      leaves_(setting_.capacity.max_leaves()) {
  PACKTREE_CHECK(static_cast<int>(params_->size()) == model_.store().size());
  AllocateObservation(1, setting_.capacity.max_items, setting_.capacity.max_leaves(), &obs_,
                      spec_.cand_features);
  log_probs_.resize(setting_.capacity.max_leaves());
  values_.resize(1);
  if (spec_.denoiser) samples_.resize(int64_t{spec_.denoiser->samples} * kProposalDim);
}

Decision NetworkPolicy::Decide(const Environment& env, Rng& rng) {
  const int32_t nb = env.num_packed(), nc = env.candidates().n;
  LayoutObservation(1, &nb, &nc, &obs_);
  WriteStateRows(setting_.bin, 0, View(env), &obs_);
  model_.Forward(params_->data(), obs_, log_probs_.data(), values_.data(), false);
  if (!proposals_)
    return nc > 0 ? Decision{GreedyCandidate(log_probs_.data(), nc), {}} : Decision{};
  // Second pass: the scheme's leaves and the admitted proposals.
  Rng r = ProposalRng(rng);
  model_.SampleDenoiser(params_->data(), &r, samples_.data());
  leaves_.CopyFrom(env.candidates());
  const Item& item = env.current_item();
  for (int32_t k = 0; k < spec_.denoiser->samples; ++k)
    AdmitPlacement(env.state(), item,
                   ProjectProposal(env.state(), item, samples_.data() + k * kProposalDim),
                   env.workspace(), CandidateSource::kProposer, &leaves_);
  StateView view = View(env);
  SetLeaves(leaves_, &view);
  const int32_t n = leaves_.n;
  if (n == 0) return {};  // scheme none and no proposal admitted: the episode ends
  LayoutObservation(1, &nb, &n, &obs_);
  WriteStateRows(setting_.bin, 0, view, &obs_);
  model_.Forward(params_->data(), obs_, log_probs_.data(), values_.data(), false);
  const int32_t i = GreedyCandidate(log_probs_.data(), n);
  if (i < nc) return {i, {}};  // a scheme leaf: the same index in env.candidates()
  return {-1, leaves_.placement(i)};
}

std::unique_ptr<Policy> NetworkPolicy::Clone() const {
  return std::make_unique<NetworkPolicy>(spec_, setting_, params_, name_, proposals_);
}

std::vector<std::string> TrainingSettingNotes(const std::string& path, const ModelConfig& config,
                                              const Setting& setting) {
  std::vector<std::string> notes;
  if (config.setting != setting.name)
    notes.push_back(path + " was trained on " + config.setting + " and is evaluated on " +
                    setting.name);
  StatusOr<Setting> trained = config.ResolveSetting();
  if (!config.setting_renamed_from.empty() && config.setting_renamed_from == setting.name) {
    notes.push_back(path + " was trained on " + setting.name +
                    " as defined before that name went to the seed paper's Table 1 environment: "
                    "it was trained on what is now " +
                    config.setting +
                    (trained.ok() ? " (" + trained->Definition() + ")" : std::string()) + "; " +
                    setting.name + " is now " + setting.Definition() + " (docs/settings.md)");
  } else {
    const std::string was = !config.setting_definition.empty()
                                ? config.setting_definition
                                : (trained.ok() ? trained->Definition() : std::string());
    if (!was.empty() && was != setting.Definition())
      notes.push_back(path + " was trained on " + was + "; it is evaluated on " +
                      setting.Definition());
  }
  if (trained.ok() && trained->capacity.max_candidates != setting.capacity.max_candidates)
    notes.push_back(path + " was trained with capacity.max_candidates=" +
                    std::to_string(trained->capacity.max_candidates) + " and is evaluated with " +
                    std::to_string(setting.capacity.max_candidates) +
                    " (the test-time cap; --set capacity.max_candidates=N changes it)");
  return notes;
}

StatusOr<std::unique_ptr<Policy>> LoadNetworkPolicy(const std::string& path, const Setting& setting,
                                                    std::vector<std::string>* notes) {
  PACKTREE_ASSIGN_OR_RETURN(Checkpoint ckpt, LoadCheckpoint(path));
  PACKTREE_ASSIGN_OR_RETURN(ModelConfig config, ModelConfig::FromJson(ckpt.config_json, path));
  StatusOr<ModelSpec> spec = ModelSpec::FromConfig(config);
  if (!spec.ok()) return InvalidArgument(path + ": " + spec.status().message());
  if (notes != nullptr) *notes = TrainingSettingNotes(path, config, setting);
  PolicyModel probe(*spec, setting, 1, false);
  if (static_cast<int64_t>(ckpt.params.size()) != probe.store().size())
    return InvalidArgument(path + ": " + std::to_string(ckpt.params.size()) +
                           " parameters, the network of its config has " +
                           std::to_string(probe.store().size()));
  if (spec->denoiser && ckpt.proposals_from_update < 0 && notes != nullptr)
    notes->push_back(path +
                     " has a diffusion proposer whose placements never joined the candidates in "
                     "training (the feasibility gate stayed closed): evaluated without proposals");
  auto params = std::make_shared<const std::vector<float>>(std::move(ckpt.params));
  return std::unique_ptr<Policy>(std::make_unique<NetworkPolicy>(*spec, setting, params, path,
                                                                 ckpt.proposals_from_update >= 0));
}

}  // namespace packtree::model
