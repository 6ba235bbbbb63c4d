#include "train/network.h"

#include <algorithm>

#include "rollout/env_batch.h"
#include "train/checkpoint.h"

namespace packtree::train {

namespace {

kernels::PolicyConfig MakePolicyConfig(const TrainConfig& c, const Setting& s, int32_t max_states,
                                       bool with_backward) {
  kernels::PolicyConfig p;
  p.type_features = {rollout::kBoxFeatures, rollout::kCandFeatures, rollout::kItemFeatures};
  p.embed_hidden = c.embed_hidden;
  p.dim = c.dim;
  p.ff_hidden = c.ff_hidden;
  p.value_hidden = c.value_hidden;
  p.encoder = c.encoder == "reference" ? kernels::PolicyEncoder::kReference
                                       : kernels::PolicyEncoder::kSwGan;
  p.lambda = c.encoder == "gat" ? 0.0 : c.lambda;
  p.max_dimension = std::max({s.bin.l, s.bin.w, s.bin.h});
  p.max_states = max_states;
  p.max_nodes_per_state = s.capacity.max_items + s.capacity.max_candidates + 1;
  p.max_rows = max_states * p.max_nodes_per_state;
  p.max_candidates = max_states * s.capacity.max_candidates;
  p.max_pairs =
      with_backward ? int64_t{max_states} * p.max_nodes_per_state * p.max_nodes_per_state : 0;
  return p;
}

}  // namespace

PolicyModel::PolicyModel(const TrainConfig& config, const Setting& setting, int32_t max_states,
                         bool with_backward)
    : max_states_(max_states) {
  net_ = std::make_unique<kernels::PolicyNetwork<float>>(
      &store_, "policy", MakePolicyConfig(config, setting, max_states, with_backward));
  store_.Finalize();
  batch_.type_rows.resize(3);
  batch_.type_features.resize(3);
  batch_.type_dst.resize(3);
}

void PolicyModel::Forward(const float* params, const rollout::BatchObservation& obs,
                          float* log_probs, float* values, bool keep) {
  PACKTREE_CHECK(obs.num_states <= max_states_);
  batch_.num_states = obs.num_states;
  batch_.node_offsets = obs.node_offsets.data();
  batch_.type_rows = {obs.num_boxes, obs.num_candidates, obs.num_states};
  batch_.type_features = {obs.box_features.data(), obs.cand_features.data(),
                          obs.item_features.data()};
  batch_.type_dst = {obs.box_node.data(), obs.cand_node.data(), obs.item_node.data()};
  batch_.positions = obs.positions.data();
  batch_.cand_offsets = obs.cand_offsets.data();
  batch_.cand_rows = obs.cand_node.data();
  batch_.cand_mask = nullptr;
  net_->Forward(params, batch_, log_probs, values, keep);
}

void PolicyModel::Backward(const float* params, float* grads, const float* dlog_probs,
                           const float* dvalues) {
  net_->Backward(params, grads, dlog_probs, dvalues);
}

std::vector<std::string> PolicyModel::ParamNames() const {
  std::vector<std::string> out;
  for (int i = 0; i < store_.num_tensors(); ++i) out.push_back(store_.name(i));
  return out;
}
std::vector<int32_t> PolicyModel::ParamRows() const {
  std::vector<int32_t> out;
  for (int i = 0; i < store_.num_tensors(); ++i) out.push_back(store_.slice(i).rows);
  return out;
}
std::vector<int32_t> PolicyModel::ParamCols() const {
  std::vector<int32_t> out;
  for (int i = 0; i < store_.num_tensors(); ++i) out.push_back(store_.slice(i).cols);
  return out;
}

NetworkPolicy::NetworkPolicy(const TrainConfig& config, const Setting& setting,
                             std::shared_ptr<const std::vector<float>> params, std::string name)
    : config_(config),
      setting_(setting),
      params_(std::move(params)),
      name_(std::move(name)),
      model_(config_, setting_, 1, false) {
  PACKTREE_CHECK(static_cast<int>(params_->size()) == model_.store().size());
  rollout::AllocateObservation(1, setting_.capacity.max_items, setting_.capacity.max_candidates,
                               &obs_);
  log_probs_.resize(setting_.capacity.max_candidates);
  values_.resize(1);
}

Decision NetworkPolicy::Decide(const Environment& env, Rng&) {
  const int32_t nb = env.num_packed(), nc = env.candidates().n;
  rollout::LayoutObservation(1, &nb, &nc, &obs_);
  rollout::WriteStateRows(setting_.bin, 0, rollout::View(env), &obs_);
  model_.Forward(params_->data(), obs_, log_probs_.data(), values_.data(), false);
  const int32_t best = static_cast<int32_t>(
      std::max_element(log_probs_.begin(), log_probs_.begin() + nc) - log_probs_.begin());
  return {best, {}};
}

std::unique_ptr<Policy> NetworkPolicy::Clone() const {
  return std::make_unique<NetworkPolicy>(config_, setting_, params_, name_);
}

namespace {

// The notes of LoadNetworkPolicy for a checkpoint trained with `config` and run on `setting`.
std::vector<std::string> TrainingSettingNotes(const std::string& path, const TrainConfig& config,
                                              const Setting& setting) {
  std::vector<std::string> notes;
  if (config.setting != setting.name)
    notes.push_back(path + " was trained on " + config.setting + " and is evaluated on " +
                    setting.name);
  StatusOr<Setting> trained = config.ResolveSetting();
  if (!config.setting_renamed_from.empty() && config.setting_renamed_from == setting.name) {
    notes.push_back(path + " was trained on " + setting.name +
                    " as defined before that name went to the seed paper's Table 1 environment: "
                    "it was trained on what is now " + config.setting +
                    (trained.ok() ? " (" + trained->Definition() + ")" : std::string()) +
                    "; " + setting.name + " is now " + setting.Definition() +
                    " (docs/settings.md)");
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

}  // namespace

StatusOr<std::unique_ptr<Policy>> LoadNetworkPolicy(const std::string& path, const Setting& setting,
                                                    std::vector<std::string>* notes) {
  PACKTREE_ASSIGN_OR_RETURN(Checkpoint ckpt, LoadCheckpoint(path));
  PACKTREE_ASSIGN_OR_RETURN(TrainConfig config, TrainConfig::FromJson(ckpt.config_json, path));
  if (notes != nullptr) *notes = TrainingSettingNotes(path, config, setting);
  PolicyModel probe(config, setting, 1, false);
  if (static_cast<int64_t>(ckpt.params.size()) != probe.store().size())
    return InvalidArgument(path + ": " + std::to_string(ckpt.params.size()) +
                           " parameters, the network of its config has " +
                           std::to_string(probe.store().size()));
  auto params = std::make_shared<const std::vector<float>>(std::move(ckpt.params));
  return std::unique_ptr<Policy>(std::make_unique<NetworkPolicy>(config, setting, params, path));
}

}  // namespace packtree::train
