#include "model/model_spec.h"

#include <algorithm>
#include <cmath>

#include "core/proposal.h"
#include "model/internal/config_json.h"
#include "model/observation.h"

namespace packtree::model {

StatusOr<Setting> ModelConfig::ResolveSetting() const {
  PACKTREE_ASSIGN_OR_RETURN(Setting s, packtree::ResolveSetting(setting, setting_overrides));
  // A proposer needs room for its placements beside the scheme's leaves: unless an override set
  // capacity.max_proposals, it is the number of samples per state.
  ReserveProposalRoom(diffusion_samples, &s);
  return s;
}

StatusOr<ModelConfig> ModelConfig::FromJson(const std::string& text, const std::string& origin) {
  ModelConfig c;
  PACKTREE_RETURN_IF_ERROR(
      internal::ParseConfigJson(text, origin, /*skip_unknown=*/true, &c,
                                [&c](auto&& visit) { ForEachModelConfigField(c, visit); }));
  return c;
}

const char* EncoderName(Encoder encoder) {
  switch (encoder) {
    case Encoder::kGat:
      return "gat";
    case Encoder::kReference:
      return "reference";
    default:
      return "sw-gan";
  }
}

ModelSpec::ModelSpec()
    : box_features(kBoxFeatures), cand_features(kCandFeatures), item_features(kItemFeatures) {}

Status ModelSpec::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    return InvalidArgument("config field '" + field + "' " + why);
  };
  if (!std::isfinite(lambda)) return bad("lambda", "must be a finite number");
  const std::pair<const char*, int32_t> sizes[] = {{"dim", dim},
                                                   {"embed_hidden", embed_hidden},
                                                   {"ff_hidden", ff_hidden},
                                                   {"value_hidden", value_hidden}};
  for (const auto& [name, value] : sizes)
    if (value <= 0)
      return bad(name, "must be positive (a network size), not " + std::to_string(value));
  const std::pair<const char*, std::pair<int32_t, int32_t>> features[] = {
      {"box_features", {box_features, kBoxFeatures}},
      {"cand_features", {cand_features, denoiser ? kCandFeaturesWithOrigin : kCandFeatures}},
      {"item_features", {item_features, kItemFeatures}}};
  for (const auto& [name, value] : features)
    if (value.first != value.second)
      return bad(name, "is " + std::to_string(value.first) + ", the observation writer gives " +
                           std::to_string(value.second) + " (model/observation.h)");
  if (denoiser) {
    const DenoiserSpec& d = *denoiser;
    if (d.samples <= 0) return bad("diffusion_samples", "must be positive");
    if (d.time_dim <= 0) return bad("diffusion_time_dim", "must be positive");
    if (d.steps <= 0) return bad("diffusion_steps", "must be positive");
    if (d.sample_steps < 0 || d.sample_steps > d.steps)
      return bad("diffusion_sample_steps", "must lie in 0..diffusion_steps (0: ancestral)");
    if (d.hidden.empty() || *std::min_element(d.hidden.begin(), d.hidden.end()) <= 0)
      return bad("diffusion_width", "and diffusion_layers must be positive");
    if (!(d.beta_start > 0 && d.beta_start <= d.beta_end && d.beta_end < 1))
      return bad("diffusion beta_start",
                 "and beta_end must satisfy 0 < beta_start <= beta_end < 1");
  }
  return Status::Ok();
}

StatusOr<ModelSpec> ModelSpec::FromConfig(const ModelConfig& c) {
  ModelSpec s;
  if (c.encoder == "sw-gan") {
    s.encoder = Encoder::kSwGan;
  } else if (c.encoder == "gat") {
    s.encoder = Encoder::kGat;
  } else if (c.encoder == "reference") {
    s.encoder = Encoder::kReference;
  } else {
    return InvalidArgument("config field 'encoder' must be sw-gan, gat or reference, not '" +
                           c.encoder + "'");
  }
  s.lambda = c.lambda;
  s.dim = c.dim;
  s.embed_hidden = c.embed_hidden;
  s.ff_hidden = c.ff_hidden;
  s.value_hidden = c.value_hidden;
  if (c.diffusion_samples < 0)
    return InvalidArgument("config field 'diffusion_samples' must be >= 0 (0: no proposer)");
  if (c.diffusion_samples > 0) {
    if (c.diffusion_layers <= 0 || c.diffusion_width <= 0)
      return InvalidArgument(
          "config field 'diffusion_layers' and 'diffusion_width' must be positive");
    DenoiserSpec d;
    d.samples = c.diffusion_samples;
    d.time_dim = c.diffusion_time_dim;
    d.steps = c.diffusion_steps;
    d.sample_steps = c.diffusion_sample_steps;
    d.hidden.assign(c.diffusion_layers, c.diffusion_width);
    s.denoiser = d;
    s.cand_features = kCandFeaturesWithOrigin;
  }
  PACKTREE_RETURN_IF_ERROR(s.Validate());
  return s;
}

kernels::PolicyConfig ModelSpec::PolicyConfig(const Setting& s, int32_t max_states,
                                              bool with_backward) const {
  kernels::PolicyConfig p;
  p.type_features = {box_features, cand_features, item_features};
  p.embed_hidden = embed_hidden;
  p.dim = dim;
  p.ff_hidden = ff_hidden;
  p.value_hidden = value_hidden;
  p.encoder = encoder == Encoder::kReference ? kernels::PolicyEncoder::kReference
                                             : kernels::PolicyEncoder::kSwGan;
  p.lambda = encoder == Encoder::kGat ? 0.0 : lambda;
  p.max_dimension = std::max({s.bin.l, s.bin.w, s.bin.h});
  p.max_states = max_states;
  p.max_nodes_per_state = s.capacity.max_items + s.capacity.max_leaves() + 1;
  p.max_rows = max_states * p.max_nodes_per_state;
  p.max_candidates = max_states * s.capacity.max_leaves();
  p.max_pairs =
      with_backward ? int64_t{max_states} * p.max_nodes_per_state * p.max_nodes_per_state : 0;
  return p;
}

kernels::DenoiserConfig ModelSpec::DenoiserConfig(int32_t max_states) const {
  PACKTREE_CHECK(denoiser.has_value());
  kernels::DenoiserConfig d;
  d.action_dim = 6;  // a placement (x, y, z, l, w, h)
  d.context_dim = dim;
  d.time_dim = denoiser->time_dim;
  d.steps = denoiser->steps;
  d.hidden.assign(denoiser->hidden.begin(), denoiser->hidden.end());
  d.beta_start = denoiser->beta_start;
  d.beta_end = denoiser->beta_end;
  d.max_rows = max_states * denoiser->samples;
  return d;
}

}  // namespace packtree::model
