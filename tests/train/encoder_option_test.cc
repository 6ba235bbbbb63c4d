// The encoder option of TrainConfig ("sw-gan", "gat", "reference"): the config accepts it (the
// layout of the "reference" network: tests/model/policy_model_test.cc), a short
// training run with it works end to end, and its checkpoint loads back as the same network
// (decisions identical to the in-memory parameters) while a different layout is rejected.
// Comparisons are exact (same code path).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <memory>

#include "core/evaluate.h"
#include "model/checkpoint.h"
#include "model/network_policy.h"
#include "train/config.h"
#include "train/trainer.h"

namespace packtree::train {
namespace {

// A tiny network and a 4-update run (the same scale as trainer_test's runs).
TrainConfig SmallReferenceConfig() {
  StatusOr<TrainConfig> c = TrainConfig::FromJson(R"({
    "setting": "pct-s1", "encoder": "reference", "num_envs": 8, "horizon": 8, "epochs": 2,
    "minibatch": 16, "val_sequences": 8, "val_every": 2, "checkpoint_every": 2,
    "warm_updates": 2, "dim": 16, "embed_hidden": 16, "ff_hidden": 32, "value_hidden": 32,
    "steps": 256, "threads": 2})",
                                                  "test");
  PACKTREE_CHECK(c.ok());
  return *c;
}

std::string Dir(const std::string& name) {
  return ::testing::TempDir() + "/packtree_encoder_" + std::to_string(::getpid()) + "_" + name;
}

TEST(EncoderOption, ConfigAcceptsReferenceAndRejectsUnknown) {
  TrainConfig c;
  ASSERT_TRUE(c.Apply("encoder=reference").ok());
  EXPECT_TRUE(c.Validate().ok());
  StatusOr<TrainConfig> back = TrainConfig::FromJson(c.ToJson(), "test");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->encoder, "reference");
  ASSERT_TRUE(c.Apply("encoder=transformer").ok());
  const Status st = c.Validate();
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("encoder"), std::string::npos) << st.message();
}

TEST(EncoderOption, ReferenceTrainsAndItsCheckpointRoundTrips) {
  const TrainConfig config = SmallReferenceConfig();
  TrainOptions o;
  o.out_dir = Dir("train");
  auto r = Train(config, o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Setting s = *NamedSetting("pct-s1");
  model::PolicyModel model(ModelSpecOf(config), s, 1, false);
  // The checkpoint matches the reference-encoder layout and not the SW-GAN one.
  StatusOr<model::Checkpoint> ckpt = model::LoadCheckpoint(r->last_checkpoint, model.ParamNames(),
                                                           model.ParamRows(), model.ParamCols());
  ASSERT_TRUE(ckpt.ok()) << ckpt.status().message();
  ASSERT_EQ(static_cast<int64_t>(ckpt->params.size()), model.store().size());
  TrainConfig sw = config;
  sw.encoder = "sw-gan";
  model::PolicyModel other(ModelSpecOf(sw), s, 1, false);
  StatusOr<model::Checkpoint> wrong = model::LoadCheckpoint(r->last_checkpoint, other.ParamNames(),
                                                            other.ParamRows(), other.ParamCols());
  EXPECT_FALSE(wrong.ok());
  // Loaded as a policy it decides exactly like a policy on the checkpoint's parameters.
  auto loaded = model::LoadNetworkPolicy(r->last_checkpoint, s);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  model::NetworkPolicy direct(ModelSpecOf(config), s,
                              std::make_shared<const std::vector<float>>(ckpt->params), "direct");
  Environment env(s);
  auto ep = RunEpisode(env, **loaded, *GenerateSequence(s, 1, 0), 1, true);
  auto ep_direct = RunEpisode(env, direct, *GenerateSequence(s, 1, 0), 1, true);
  ASSERT_TRUE(ep.ok() && ep_direct.ok());
  EXPECT_GT(ep->num_packed, 3);
  EXPECT_EQ(ep->placements, ep_direct->placements);
}

}  // namespace
}  // namespace packtree::train
