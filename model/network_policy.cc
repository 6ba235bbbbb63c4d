#include "model/network_policy.h"

#include <utility>

#include "model/checkpoint.h"

namespace packtree::model {

NetworkPolicy::NetworkPolicy(const ModelSpec& spec, const Setting& setting,
                             std::shared_ptr<const std::vector<float>> params, std::string name)
    : spec_(spec),
      setting_(setting),
      params_(std::move(params)),
      name_(std::move(name)),
      model_(spec_, setting_, 1, false) {
  PACKTREE_CHECK(static_cast<int>(params_->size()) == model_.store().size());
  AllocateObservation(1, setting_.capacity.max_items, setting_.capacity.max_candidates, &obs_);
  log_probs_.resize(setting_.capacity.max_candidates);
  values_.resize(1);
}

Decision NetworkPolicy::Decide(const Environment& env, Rng&) {
  const int32_t nb = env.num_packed(), nc = env.candidates().n;
  LayoutObservation(1, &nb, &nc, &obs_);
  WriteStateRows(setting_.bin, 0, View(env), &obs_);
  model_.Forward(params_->data(), obs_, log_probs_.data(), values_.data(), false);
  return {GreedyCandidate(log_probs_.data(), nc), {}};
}

std::unique_ptr<Policy> NetworkPolicy::Clone() const {
  return std::make_unique<NetworkPolicy>(spec_, setting_, params_, name_);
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
  auto params = std::make_shared<const std::vector<float>>(std::move(ckpt.params));
  return std::unique_ptr<Policy>(std::make_unique<NetworkPolicy>(*spec, setting, params, path));
}

}  // namespace packtree::model
