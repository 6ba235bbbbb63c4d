// The policy network as every user runs it (train/, `packtree eval`, the coming deploy runtime):
// kernels::PolicyNetwork sized by a ModelSpec for a Setting, fed from a model::BatchObservation,
// and, when the spec has one, the denoiser conditioned on the network's hbar. The parameter
// layout (docs/checkpoint_format.md) is the network's tensors, then the denoiser's: a spec
// without a denoiser has exactly the layout every committed checkpoint was written with.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/random.h"
#include "kernels/diffusion.h"
#include "kernels/parameter_store.h"
#include "kernels/policy.h"
#include "model/model_spec.h"
#include "model/observation.h"

namespace packtree::model {

class PolicyModel {
 public:
  // max_states: states per Forward; with_backward sizes the attention buffers for training.
  // Precondition: spec.Validate() is OK.
  PolicyModel(const ModelSpec& spec, const Setting& setting, int32_t max_states,
              bool with_backward);

  const ModelSpec& spec() const { return spec_; }
  kernels::ParameterStore<float>& store() { return store_; }
  const kernels::ParameterStore<float>& store() const { return store_; }
  kernels::PolicyNetwork<float>& net() { return *net_; }
  int32_t max_states() const { return max_states_; }

  // Initialises every tensor: the network's (the draws of kernels::PolicyNetwork::Init), then the
  // denoiser's.
  void Init(Rng& rng, float* params) const;

  // log_probs (obs.num_candidates), values (obs.num_states).
  void Forward(const float* params, const BatchObservation& obs, float* log_probs, float* values,
               bool keep_for_backward);
  // dhbar_extra (num_states x dim, or null): a gradient on hbar from elsewhere (the denoiser's
  // conditioning), added to the heads'.
  void Backward(const float* params, float* grads, const float* dlog_probs, const float* dvalues,
                const float* dhbar_extra = nullptr);
  // hbar (num_states x dim) of the last Forward.
  const float* hbar() const { return net_->hbar(); }

  // The denoiser (null when the spec has none) and its sampling on the hbar of the last Forward:
  // spec().denoiser->samples placements per state of that Forward, out (num_states * samples x 6),
  // one generator per state; DDIM with ddim_steps (-1: the spec's sample_steps; 0: ancestral).
  kernels::Denoiser<float>* denoiser() { return denoiser_.get(); }
  void SampleDenoiser(const float* params, Rng* rngs, float* out, int ddim_steps = -1,
                      double eta = 0.0);

  std::vector<std::string> ParamNames() const;
  std::vector<int32_t> ParamRows() const;
  std::vector<int32_t> ParamCols() const;

 private:
  ModelSpec spec_;
  kernels::ParameterStore<float> store_;
  std::unique_ptr<kernels::PolicyNetwork<float>> net_;
  std::unique_ptr<kernels::Denoiser<float>> denoiser_;
  kernels::PolicyBatch<float> batch_;
  int32_t max_states_;
};

// The greedy choice over one state's candidates: the index of the highest log-probability (the
// first of equal ones). n >= 1.
int32_t GreedyCandidate(const float* log_probs, int32_t n);

}  // namespace packtree::model
