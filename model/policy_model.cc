#include "model/policy_model.h"

#include <algorithm>

namespace packtree::model {

PolicyModel::PolicyModel(const ModelSpec& spec, const Setting& setting, int32_t max_states,
                         bool with_backward)
    : spec_(spec), max_states_(max_states) {
  PACKTREE_CHECK_MSG(spec.Validate().ok(), spec.Validate().message());
  // Registration order is the parameter layout: the network, then the denoiser.
  net_ = std::make_unique<kernels::PolicyNetwork<float>>(
      &store_, "policy", spec.PolicyConfig(setting, max_states, with_backward));
  if (spec.denoiser)
    denoiser_ = std::make_unique<kernels::Denoiser<float>>(&store_, "denoiser",
                                                           spec.DenoiserConfig(max_states));
  store_.Finalize();
  batch_.type_rows.resize(3);
  batch_.type_features.resize(3);
  batch_.type_dst.resize(3);
}

void PolicyModel::Init(Rng& rng, float* params) const {
  net_->Init(rng, params);
  if (denoiser_) denoiser_->Init(rng, params);
}

void PolicyModel::Forward(const float* params, const BatchObservation& obs, float* log_probs,
                          float* values, bool keep) {
  PACKTREE_CHECK(obs.num_states <= max_states_);
  PACKTREE_CHECK_MSG(obs.cand_dim == spec_.cand_features,
                     "PolicyModel: the observation's candidate rows are not the network's width");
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
                           const float* dvalues, const float* dhbar_extra) {
  net_->Backward(params, grads, dlog_probs, dvalues, dhbar_extra);
}

void PolicyModel::SampleDenoiser(const float* params, Rng* rngs, float* out, int ddim_steps,
                                 double eta) {
  PACKTREE_CHECK_MSG(denoiser_ != nullptr, "PolicyModel: the spec has no denoiser");
  denoiser_->Sample(params, batch_.num_states, spec_.denoiser->samples, net_->hbar(), rngs, out,
                    ddim_steps < 0 ? spec_.denoiser->sample_steps : ddim_steps, eta);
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

int32_t GreedyCandidate(const float* log_probs, int32_t n) {
  return static_cast<int32_t>(std::max_element(log_probs, log_probs + n) - log_probs);
}

}  // namespace packtree::model
