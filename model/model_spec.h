// What defines a trained network, in two forms:
//   ModelConfig  the keys of a training config that the model reads (the network's sizes and the
//                setting it was trained on), exactly as `packtree train` writes them
//                (docs/training.md); TrainConfig extends it with the trainer's keys, and a
//                checkpoint's config_json is read into it without the trainer.
//   ModelSpec    the typed, validated network: encoder, sizes, the observation's feature sizes,
//                an optional denoiser; it sizes kernels::PolicyNetwork and kernels::Denoiser.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/setting.h"
#include "core/status.h"
#include "kernels/diffusion.h"
#include "kernels/policy.h"

namespace packtree::model {

struct ModelConfig {
  // What the network is trained on.
  std::string setting = "pct-s1";
  std::vector<std::string> setting_overrides;  // key=value for the Setting; JSON key "overrides"
  // Setting::Definition() of the resolved setting (TrainConfig::ToJson fills it in when empty).
  std::string setting_definition;
  // Not in the JSON: set when an old config (one without setting_definition) names a preset that
  // has since been renamed (seed-e1 -> seed-c1, seed-e2 -> seed-c2); `setting` then holds the new
  // name and this the name the file used.
  std::string setting_renamed_from;
  // The network (kernels/policy.h). "sw-gan" (lambda > 0), "gat" (SW-GAN with lambda forced to 0)
  // or "reference" (the PCT reference encoder: scaled dot-product attention + residual FF;
  // lambda unused).
  std::string encoder = "sw-gan";
  double lambda = 1.0;  // SW-GAN distance penalty weight
  int32_t dim = 64;
  int32_t embed_hidden = 64;
  int32_t ff_hidden = 128;
  int32_t value_hidden = 128;
  // The diffusion proposer (docs/diffusion.md): diffusion_samples placements sampled per state
  // (0: no proposer, the network of every earlier checkpoint), by a DDPM of diffusion_steps steps
  // (linear beta 1e-4 .. 0.02) sampled with diffusion_sample_steps DDIM steps (0: ancestral, all
  // diffusion_steps), an MLP of diffusion_layers x diffusion_width on [x_t, E[t], hbar].
  int32_t diffusion_samples = 0;
  int32_t diffusion_steps = 1000;
  int32_t diffusion_sample_steps = 10;
  int32_t diffusion_layers = 2;
  int32_t diffusion_width = 128;
  int32_t diffusion_time_dim = 32;

  // The Setting named by `setting` with setting_overrides applied (with a proposer and no
  // capacity.max_proposals override, max_proposals = diffusion_samples).
  StatusOr<Setting> ResolveSetting() const;
  // Reads this struct's keys from a config JSON object (e.g. a checkpoint's config_json); the
  // trainer's other keys are skipped. Errors name `origin` and the field.
  static StatusOr<ModelConfig> FromJson(const std::string& json_text, const std::string& origin);
};

// The JSON keys of ModelConfig: f(key, field) for each (one table for JSON in, JSON out and
// key=value overrides; TrainConfig's table starts with this one).
template <typename F>
void ForEachModelConfigField(ModelConfig& c, F&& f) {
  f("setting", c.setting);
  f("overrides", c.setting_overrides);
  f("setting_definition", c.setting_definition);
  f("encoder", c.encoder);
  f("lambda", c.lambda);
  f("dim", c.dim);
  f("embed_hidden", c.embed_hidden);
  f("ff_hidden", c.ff_hidden);
  f("value_hidden", c.value_hidden);
  f("diffusion_samples", c.diffusion_samples);
  f("diffusion_steps", c.diffusion_steps);
  f("diffusion_sample_steps", c.diffusion_sample_steps);
  f("diffusion_layers", c.diffusion_layers);
  f("diffusion_width", c.diffusion_width);
  f("diffusion_time_dim", c.diffusion_time_dim);
}

enum class Encoder { kSwGan, kGat, kReference };
const char* EncoderName(Encoder encoder);  // "sw-gan", "gat", "reference"

// The diffusion proposer's denoiser (kernels/diffusion.h), conditioned on the policy's hbar of
// the first pass (docs/diffusion.md). Off by default (ModelSpec::denoiser empty); the config key
// diffusion_samples > 0 enables it.
struct DenoiserSpec {
  int32_t samples = 16;       // N_a placements sampled per state
  int32_t time_dim = 32;      // D_t
  int32_t steps = 1000;       // T
  int32_t sample_steps = 10;  // DDIM steps when sampling (0: ancestral, T steps)
  std::vector<int32_t> hidden = {128, 128};
  double beta_start = 1e-4;
  double beta_end = 0.02;
};

struct ModelSpec {
  Encoder encoder = Encoder::kSwGan;
  double lambda = 1.0;  // SW-GAN only (kGat runs SW-GAN with 0)
  int32_t dim = 64;
  int32_t embed_hidden = 64;
  int32_t ff_hidden = 128;
  int32_t value_hidden = 128;
  // Features per node type; what the observation writer produces (model/observation.h).
  int32_t box_features, cand_features, item_features;
  std::optional<DenoiserSpec> denoiser;

  ModelSpec();  // the defaults of ModelConfig, the observation's feature sizes, no denoiser
  // OK, or InvalidArgument "config field 'NAME' ..." naming the first bad field.
  Status Validate() const;
  // The spec of `config` (TrainConfig or a checkpoint's ModelConfig), validated.
  static StatusOr<ModelSpec> FromConfig(const ModelConfig& config);

  // The network sized for `setting`: max_states states per call; with_backward sizes the
  // attention buffers for training. Precondition: Validate() is OK.
  kernels::PolicyConfig PolicyConfig(const Setting& setting, int32_t max_states,
                                     bool with_backward) const;
  // The denoiser for max_states states of denoiser->samples rows each. Precondition: denoiser.
  kernels::DenoiserConfig DenoiserConfig(int32_t max_states) const;
};

}  // namespace packtree::model
