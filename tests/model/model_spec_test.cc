// ModelSpec and ModelConfig: the sizes come from the observation writer, every invalid field is
// named, and a checkpoint's config JSON is read (the trainer's keys skipped) by the same table
// the trainer uses (TrainConfig's side of that: tests/train/encoder_option_test.cc).
#include "model/model_spec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "model/observation.h"

namespace packtree::model {
namespace {

void ExpectNamesField(const Status& st, const std::string& field) {
  ASSERT_FALSE(st.ok()) << "expected an error naming " << field;
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("'" + field + "'"), std::string::npos) << st.message();
}

TEST(ModelSpec, TheFeatureSizesAreTheObservationWritersAndSizeTheNetwork) {
  const ModelSpec spec;
  EXPECT_EQ(spec.box_features, kBoxFeatures);
  EXPECT_EQ(spec.cand_features, kCandFeatures);
  EXPECT_EQ(spec.item_features, kItemFeatures);
  EXPECT_FALSE(spec.denoiser.has_value());
  const Setting s = *NamedSetting("pct-s1");
  const kernels::PolicyConfig p = spec.PolicyConfig(s, 4, false);
  EXPECT_EQ(p.type_features, (std::vector<int>{8, 10, 4}));
  EXPECT_EQ(p.max_states, 4);
  EXPECT_EQ(p.max_nodes_per_state, s.capacity.max_items + s.capacity.max_candidates + 1);
  EXPECT_EQ(p.max_candidates, 4 * s.capacity.max_candidates);
  EXPECT_EQ(p.max_pairs, 0);
  EXPECT_EQ(p.max_dimension, 10.0);
  EXPECT_EQ(spec.PolicyConfig(s, 4, true).max_pairs,
            int64_t{4} * p.max_nodes_per_state * p.max_nodes_per_state);
}

TEST(ModelSpec, FromConfigMapsTheEncoderNames) {
  ModelConfig c;
  c.lambda = 0.5;
  const Setting s = *NamedSetting("pct-s1");
  for (auto [name, encoder] : {std::pair<const char*, Encoder>{"sw-gan", Encoder::kSwGan},
                               {"gat", Encoder::kGat},
                               {"reference", Encoder::kReference}}) {
    c.encoder = name;
    StatusOr<ModelSpec> spec = ModelSpec::FromConfig(c);
    ASSERT_TRUE(spec.ok()) << spec.status().message();
    EXPECT_EQ(spec->encoder, encoder);
    EXPECT_STREQ(EncoderName(spec->encoder), name);
    const kernels::PolicyConfig p = spec->PolicyConfig(s, 1, false);
    EXPECT_EQ(p.encoder, encoder == Encoder::kReference ? kernels::PolicyEncoder::kReference
                                                        : kernels::PolicyEncoder::kSwGan);
    EXPECT_EQ(p.lambda, encoder == Encoder::kGat ? 0.0 : 0.5);  // gat: SW-GAN without the penalty
  }
}

TEST(ModelSpec, EveryInvalidFieldIsNamed) {
  ModelConfig c;
  c.encoder = "transformer";
  ExpectNamesField(ModelSpec::FromConfig(c).status(), "encoder");
  for (const char* field : {"dim", "embed_hidden", "ff_hidden", "value_hidden"}) {
    ModelConfig d;
    if (std::string(field) == "dim") d.dim = 0;
    if (std::string(field) == "embed_hidden") d.embed_hidden = -1;
    if (std::string(field) == "ff_hidden") d.ff_hidden = 0;
    if (std::string(field) == "value_hidden") d.value_hidden = 0;
    ExpectNamesField(ModelSpec::FromConfig(d).status(), field);
  }
  ModelConfig nan;
  nan.lambda = std::nan("");
  ExpectNamesField(ModelSpec::FromConfig(nan).status(), "lambda");

  ModelSpec stale;  // the sizes kernels/policy.h once defaulted to
  stale.box_features = 9;
  ExpectNamesField(stale.Validate(), "box_features");
  EXPECT_NE(stale.Validate().message().find("the observation writer gives 8"), std::string::npos);
  ModelSpec denoised;
  denoised.denoiser.emplace();
  // A proposer's network reads the origin feature: without it the spec is refused.
  ExpectNamesField(denoised.Validate(), "cand_features");
  denoised.cand_features = kCandFeaturesWithOrigin;
  EXPECT_TRUE(denoised.Validate().ok());
  denoised.denoiser->samples = 0;
  ExpectNamesField(denoised.Validate(), "diffusion_samples");
  denoised.denoiser.emplace();
  denoised.denoiser->hidden = {};
  ExpectNamesField(denoised.Validate(), "diffusion_width");
  denoised.denoiser.emplace();
  denoised.denoiser->sample_steps = denoised.denoiser->steps + 1;
  ExpectNamesField(denoised.Validate(), "diffusion_sample_steps");
  denoised.denoiser.emplace();
  denoised.denoiser->beta_end = 1.5;
  ExpectNamesField(denoised.Validate(), "diffusion beta_start");
  // The config keys: diffusion_samples > 0 builds the denoiser and the origin feature.
  ModelConfig with_proposer;
  with_proposer.diffusion_samples = 8;
  with_proposer.diffusion_layers = 3;
  with_proposer.diffusion_width = 32;
  StatusOr<ModelSpec> built = ModelSpec::FromConfig(with_proposer);
  ASSERT_TRUE(built.ok()) << built.status().message();
  ASSERT_TRUE(built->denoiser.has_value());
  EXPECT_EQ(built->denoiser->samples, 8);
  EXPECT_EQ(built->denoiser->hidden, std::vector<int32_t>({32, 32, 32}));
  EXPECT_EQ(built->cand_features, kCandFeaturesWithOrigin);
  with_proposer.diffusion_samples = -1;
  ExpectNamesField(ModelSpec::FromConfig(with_proposer).status(), "diffusion_samples");
  // Its setting gets room for the proposals unless an override chose it.
  with_proposer.diffusion_samples = 8;
  EXPECT_EQ(with_proposer.ResolveSetting()->capacity.max_proposals, 8);
  with_proposer.setting_overrides = {"capacity.max_proposals=3"};
  EXPECT_EQ(with_proposer.ResolveSetting()->capacity.max_proposals, 3);
  EXPECT_EQ(ModelConfig().ResolveSetting()->capacity.max_proposals, 0);
}

TEST(ModelConfig, FromJsonReadsTheModelKeysAndSkipsTheTrainers) {
  StatusOr<ModelConfig> c = ModelConfig::FromJson(R"({
    "setting": "zhao-cut2", "overrides": ["orientations=2"], "encoder": "gat", "lambda": 0,
    "dim": 32, "embed_hidden": 16, "ff_hidden": 48, "value_hidden": 40,
    "num_envs": 64, "learning_rate": 3e-4, "a_key_of_a_later_trainer": [1, 2]})",
                                                  "ckpt.h5");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->setting, "zhao-cut2");
  EXPECT_EQ(c->setting_overrides, (std::vector<std::string>{"orientations=2"}));
  EXPECT_EQ(c->encoder, "gat");
  EXPECT_EQ(c->lambda, 0.0);
  EXPECT_EQ(c->dim, 32);
  EXPECT_EQ(c->embed_hidden, 16);
  EXPECT_EQ(c->ff_hidden, 48);
  EXPECT_EQ(c->value_hidden, 40);
  StatusOr<Setting> s = c->ResolveSetting();
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->name, "zhao-cut2");
}

TEST(ModelConfig, FromJsonErrorsNameTheOriginAndTheField) {
  StatusOr<ModelConfig> wrong = ModelConfig::FromJson(R"({"dim": "wide"})", "a.h5");
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().message(), "a.h5: field 'dim' has the wrong type");
  StatusOr<ModelConfig> range = ModelConfig::FromJson(R"({"dim": 1e12})", "a.h5");
  ASSERT_FALSE(range.ok());
  EXPECT_EQ(range.status().message(), "a.h5: field 'dim' is out of range (1000000000000.0)");
  StatusOr<ModelConfig> text = ModelConfig::FromJson("{", "a.h5");
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().message().find("a.h5: invalid JSON"), 0u) << text.status().message();
  EXPECT_FALSE(ModelConfig::FromJson("[1]", "a.h5").ok());
}

TEST(ModelConfig, OldConfigsOnRenamedPresetsMapToTheirNewNames) {
  StatusOr<ModelConfig> old = ModelConfig::FromJson(R"({"setting": "seed-e1"})", "old.h5");
  ASSERT_TRUE(old.ok());
  EXPECT_EQ(old->setting, "seed-c1");
  EXPECT_EQ(old->setting_renamed_from, "seed-e1");
  StatusOr<ModelConfig> defined =
      ModelConfig::FromJson(R"({"setting": "seed-e1", "setting_definition": "x"})", "new.h5");
  ASSERT_TRUE(defined.ok());
  EXPECT_EQ(defined->setting, "seed-e1");  // a config with a definition is never renamed
  EXPECT_TRUE(defined->setting_renamed_from.empty());
}

}  // namespace
}  // namespace packtree::model
