// The bundle and the C++ runtime: the setting keys, SHA-256 and the file round trip; one refusal
// with its reason for each way a bundle can be bad; decisions bit-identical with eval's path
// (core's RunEpisode with the checkpoint's NetworkPolicy) over whole episodes, with and without
// a diffusion proposer; every error path of Decide / Observe.
#include "deploy/runtime/runtime.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "core/evaluate.h"
#include "core/random.h"
#include "deploy/runtime/bundle.h"
#include "model/checkpoint.h"
#include "model/network_policy.h"
#include "model/policy_model.h"
#include "tests/model/files.h"

namespace packtree::deploy {
namespace {

using model::testing::ReadBytes;
using model::testing::TempDir;

std::string ModelPath(const std::string& name) {
  const char* src = std::getenv("PACKTREE_SOURCE_DIR");
  return std::string(src ? src : ".") + "/models/" + name;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// The pct-s1 model's bundle (3 golden episodes), written once for the whole program.
class BundleTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(TempDir("deploy_runtime"));
    setting_ = new Setting(*NamedSetting("pct-s1"));
    StatusOr<Bundle> b = BundleFromCheckpoint(ModelPath("pct-s1.h5"), *setting_, 3, 1);
    ASSERT_TRUE(b.ok()) << b.status().message();
    bundle_ = new Bundle(*b);
    path_ = new std::string(*dir_ + "/pct-s1.h5");
    ASSERT_TRUE(WriteBundle(*path_, *bundle_).ok());
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete setting_;
    delete bundle_;
    delete path_;
  }
  // A copy of the bundle at a new path, edited by `edit` (HDF5 API) and resealed.
  std::string EditedCopy(const std::string& name, const std::function<void(hid_t)>& edit) {
    const std::string p = *dir_ + "/" + name;
    WriteBytes(p, ReadBytes(*path_));
    {
      hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
      EXPECT_GE(f, 0);
      edit(f);
      H5Fclose(f);
    }
    EXPECT_TRUE(SealBundleFile(p).ok());
    return p;
  }
  // Runtime::Open's refusal of `p`: its message, checked to be one line naming the file.
  std::string Refusal(const std::string& p) {
    StatusOr<std::unique_ptr<Runtime>> rt = Runtime::Open(p);
    EXPECT_FALSE(rt.ok()) << p;
    if (rt.ok()) return "";
    const std::string& m = rt.status().message();
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_EQ(m.rfind("bundle " + p + ": ", 0), 0u) << m;
    return m;
  }

  static std::string* dir_;
  static Setting* setting_;
  static Bundle* bundle_;
  static std::string* path_;
};
std::string* BundleTest::dir_ = nullptr;
Setting* BundleTest::setting_ = nullptr;
Bundle* BundleTest::bundle_ = nullptr;
std::string* BundleTest::path_ = nullptr;

TEST(SettingKeys, RebuildEveryPresetExactly) {
  for (const std::string& name : NamedSettingNames()) {
    Setting s = *NamedSetting(name);
    if (s.items.kind == ItemSourceKind::kFile) continue;  // needs its file, not a robot setting
    for (const char* extra : {"", "reward.alpha=0.1", "items.density=0.3"}) {
      if (*extra) {
        ASSERT_TRUE(ApplyOverride(s, extra).ok());
      }
      StatusOr<Setting> back = SettingFromKeys(name, SettingKeys(s));
      ASSERT_TRUE(back.ok()) << name << ": " << back.status().message();
      EXPECT_EQ(SettingKeys(*back), SettingKeys(s)) << name;
      EXPECT_EQ(back->Definition(), s.Definition()) << name;
      EXPECT_EQ(back->name, name);
      EXPECT_EQ(back->reward.alpha, s.reward.alpha);
      EXPECT_EQ(back->items.density, s.items.density);
      EXPECT_EQ(back->capacity.max_leaves(), s.capacity.max_leaves());
    }
  }
  EXPECT_FALSE(SettingFromKeys("x", {"orientations=4"}).ok());
}

TEST(Sha256, KnownAnswers) {  // FIPS 180-2, appendix B.1 and the empty message
  EXPECT_EQ(HexDigest(Sha256("abc", 3)),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(HexDigest(Sha256("", 0)),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST_F(BundleTest, RoundTripIsExactAndTheBytesAreDeterministic) {
  std::string sha;
  StatusOr<Bundle> back = ReadBundle(*path_, &sha);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->source, "pct-s1.h5");
  EXPECT_EQ(back->setting_name, "pct-s1");
  EXPECT_EQ(back->setting_definition, setting_->Definition());
  EXPECT_EQ(back->setting_keys, SettingKeys(*setting_));
  EXPECT_EQ(back->model_json, bundle_->model_json);
  EXPECT_FALSE(back->proposals);
  EXPECT_EQ(back->param_names, bundle_->param_names);
  EXPECT_EQ(back->param_rows, bundle_->param_rows);
  EXPECT_EQ(back->param_cols, bundle_->param_cols);
  EXPECT_EQ(back->params, bundle_->params);
  ASSERT_EQ(back->golden.size(), 3u);
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(back->golden[e].seed, TestEpisodeSeed(1, static_cast<int64_t>(e)));
    EXPECT_EQ(back->golden[e].items, bundle_->golden[e].items);
    EXPECT_EQ(back->golden[e].placements, bundle_->golden[e].placements);
    EXPECT_GT(back->golden[e].placements.size(), 5u);
  }
  // The same bundle gives the same bytes; the digest is the SHA-256 of the file without its
  // trailer, and the trailer stores it.
  const std::string again = *dir_ + "/again.h5";
  ASSERT_TRUE(WriteBundle(again, *bundle_).ok());
  const std::string bytes = ReadBytes(*path_);
  EXPECT_EQ(ReadBytes(again), bytes);
  const size_t n = bytes.size() - kBundleTrailerBytes;
  EXPECT_EQ(sha, HexDigest(Sha256(bytes.data(), n)));
  EXPECT_EQ(bytes.substr(n, 8), "PKTRBNDL");
  EXPECT_EQ(
      bytes.compare(n + 16, 32,
                    std::string(reinterpret_cast<const char*>(Sha256(bytes.data(), n).data()), 32)),
      0);
  // The network's keys only, none of the trainer's.
  const nlohmann::json j = nlohmann::json::parse(back->model_json);
  EXPECT_TRUE(j.contains("dim") && j.contains("encoder") && j.contains("diffusion_samples"));
  EXPECT_FALSE(j.contains("lr") || j.contains("num_envs"));
}

TEST_F(BundleTest, OpenReplaysTheGoldenEpisodes) {
  StatusOr<std::unique_ptr<Runtime>> rt = Runtime::Open(*path_);
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  const BundleInfo& i = (*rt)->info();
  int64_t decisions = 0;
  for (const GoldenEpisode& g : bundle_->golden) decisions += static_cast<int64_t>(g.items.size());
  EXPECT_EQ(i.golden_decisions, decisions);
  EXPECT_EQ(i.golden_episodes, 3);
  EXPECT_EQ(i.setting_name, "pct-s1");
  EXPECT_EQ(i.sha256.size(), 64u);
  EXPECT_FALSE(i.has_proposer);
  EXPECT_FALSE((*rt)->decision_pending());
}

TEST_F(BundleTest, DamagedFilesAreRefusedWithTheReason) {
  const std::string bytes = ReadBytes(*path_);
  // One flipped byte anywhere in the HDF5 part or the stored digest.
  for (size_t at : {size_t{0}, bytes.size() / 2, bytes.size() - kBundleTrailerBytes + 20}) {
    std::string b = bytes;
    b[at] ^= 0x01;
    const std::string p = *dir_ + "/flipped.h5";
    WriteBytes(p, b);
    EXPECT_NE(Refusal(p).find("SHA-256 mismatch"), std::string::npos) << at;
  }
  // Truncated: by one byte, to half, to nothing.
  for (size_t keep : {bytes.size() - 1, bytes.size() / 2, size_t{0}}) {
    const std::string p = *dir_ + "/truncated.h5";
    WriteBytes(p, bytes.substr(0, keep));
    EXPECT_NE(Refusal(p).find("truncated"), std::string::npos) << keep;
  }
  // Bytes appended after the trailer (the trailer is no longer at the end), or spliced in.
  {
    const std::string p = *dir_ + "/spliced.h5";
    const size_t n = bytes.size() - kBundleTrailerBytes;
    WriteBytes(p, bytes.substr(0, n) + "xx" + bytes.substr(n));
    EXPECT_NE(Refusal(p).find("the trailer records"), std::string::npos);
  }
  // A checkpoint is not a bundle; a missing file.
  EXPECT_NE(Refusal(ModelPath("pct-s1.h5")).find("no bundle trailer"), std::string::npos);
  EXPECT_NE(Refusal(*dir_ + "/none.h5").find("no such file"), std::string::npos);
}

TEST_F(BundleTest, EditedFilesAreRefusedWithTheReason) {
  // Another schema version (resealed, so the SHA-256 matches).
  const std::string schema = EditedCopy("schema.h5", [](hid_t f) {
    const int32_t v = 2;
    hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_INT32, &v);
    H5Aclose(a);
  });
  EXPECT_NE(Refusal(schema).find("schema version 2, this runtime reads version 1"),
            std::string::npos);
  // Another format.
  const std::string format = EditedCopy("format.h5", [](hid_t f) {
    H5Adelete(f, "format");
    H5Aclose(
        H5Acreate2(f, "format", H5T_STD_I32LE, H5Screate(H5S_SCALAR), H5P_DEFAULT, H5P_DEFAULT));
  });
  EXPECT_NE(Refusal(format).find("not a packtree bundle"), std::string::npos);
  // Each missing field is named.
  for (const char* attr : {"setting_definition", "model_json", "setting_name"}) {
    const std::string p = EditedCopy("missing.h5", [&](hid_t f) { H5Adelete(f, attr); });
    EXPECT_NE(Refusal(p).find(std::string("no attribute '") + attr + "'"), std::string::npos);
  }
  const std::string proposals =
      EditedCopy("missing.h5", [](hid_t f) { H5Adelete(f, "proposals"); });
  EXPECT_NE(Refusal(proposals).find("missing attribute proposals"), std::string::npos);
  for (const char* ds : {"params", "setting_keys", "golden_seeds", "golden_placements"}) {
    const std::string p = EditedCopy("missing.h5", [&](hid_t f) { H5Ldelete(f, ds, H5P_DEFAULT); });
    EXPECT_NE(Refusal(p).find(std::string("missing dataset ") + ds), std::string::npos);
  }
}

TEST_F(BundleTest, ChangedContentIsRefusedWithTheReason) {
  const auto written = [&](const std::string& name, const std::function<void(Bundle&)>& edit) {
    Bundle b = *bundle_;
    edit(b);
    const std::string p = *dir_ + "/" + name;
    EXPECT_TRUE(WriteBundle(p, b).ok());
    return p;
  };
  // A changed golden answer: the runtime's decision differs at that item.
  const std::string golden =
      written("golden.h5", [](Bundle& b) { b.golden[1].placements[2].x ^= 1; });
  EXPECT_NE(Refusal(golden).find("golden episode 1, item 2: the bundle expects"),
            std::string::npos);
  // A golden episode that claims a full container where the runtime places the item.
  const std::string full = written("full.h5", [](Bundle& b) {
    b.golden[0].placements.resize(3);
    b.golden[0].items.resize(4);
  });
  EXPECT_NE(Refusal(full).find("golden episode 0, item 3: the bundle expects no placement"),
            std::string::npos);
  // A definition that the keys do not give; keys that are not a setting.
  const std::string def = written("definition.h5", [](Bundle& b) { b.setting_definition += "!"; });
  EXPECT_NE(Refusal(def).find("setting_keys define"), std::string::npos);
  const std::string keys =
      written("keys.h5", [](Bundle& b) { b.setting_keys.push_back("orientations=4"); });
  EXPECT_NE(Refusal(keys).find("setting_keys: override 'orientations'"), std::string::npos);
  // Weights of another network.
  const std::string layout = written("layout.h5", [](Bundle& b) { b.param_names[1] += "x"; });
  EXPECT_NE(Refusal(layout).find("parameter layout: tensor 1 is"), std::string::npos);
  const std::string json =
      written("json.h5", [](Bundle& b) { b.model_json = "{\"dim\": \"wide\"}"; });
  EXPECT_NE(Refusal(json).find("field 'dim' has the wrong type"), std::string::npos);
  // WriteBundle refuses what it could not read back.
  Bundle bad = *bundle_;
  bad.params.pop_back();
  EXPECT_EQ(WriteBundle(*dir_ + "/bad.h5", bad).code(), StatusCode::kInvalidArgument);
  bad = *bundle_;
  bad.golden[0].placements.clear();
  EXPECT_EQ(WriteBundle(*dir_ + "/bad.h5", bad).code(), StatusCode::kInvalidArgument);
}

// Plays `count` generated sequences of `setting` (eval's --seed `seed`) with eval's path and with
// the runtime, and compares every placement and where each episode ends. proposals (optional)
// receives the number of runtime decisions that chose a proposal, ended_early (optional) the
// number of episodes the runtime ended before their last item.
void ExpectRuntimeMatchesEval(const std::string& checkpoint, const std::string& bundle,
                              const Setting& setting, int count, uint64_t seed,
                              int64_t* proposals = nullptr, int* ended_early = nullptr) {
  StatusOr<std::unique_ptr<Policy>> policy = model::LoadNetworkPolicy(checkpoint, setting);
  EXPECT_TRUE(policy.ok()) << policy.status().message();
  StatusOr<std::unique_ptr<Runtime>> rt = Runtime::Open(bundle);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  if (!policy.ok() || !rt.ok()) return;
  Environment env(setting);
  int64_t chosen = 0;
  int early = 0;
  for (int k = 0; k < count; ++k) {
    const ItemSequence items = *GenerateSequence(setting, seed, k);
    const uint64_t episode_seed = TestEpisodeSeed(seed, k);
    StatusOr<EpisodeResult> eval = RunEpisode(env, **policy, items, episode_seed, true);
    ASSERT_TRUE(eval.ok()) << eval.status().message();
    (*rt)->Reset(episode_seed);
    std::vector<Box3> placed;
    bool full = false;
    for (const Item& item : items) {
      StatusOr<std::optional<Placement>> d = (*rt)->Decide(item);
      ASSERT_TRUE(d.ok()) << d.status().message();
      if (!d->has_value()) {
        full = true;
        break;
      }
      chosen += (*d)->from_proposal;
      placed.push_back((*d)->box);
      ASSERT_TRUE((*rt)->Observe(**d).ok());
    }
    EXPECT_EQ(placed, eval->placements) << "sequence " << k;
    EXPECT_EQ(full, eval->placements.size() < items.size()) << "sequence " << k;
    EXPECT_EQ((*rt)->environment().utilization(), eval->utilization) << "sequence " << k;
    early += full;
  }
  if (proposals) *proposals = chosen;
  if (ended_early) *ended_early = early;
}

TEST_F(BundleTest, DecisionsAreBitIdenticalWithEvalOverWholeEpisodes) {
  // 20 sequences of eval's --seed 1 and 20 of --seed 9 (the goldens used --seed 1's first 3).
  ExpectRuntimeMatchesEval(ModelPath("pct-s1.h5"), *path_, *setting_, 20, 1);
  ExpectRuntimeMatchesEval(ModelPath("pct-s1.h5"), *path_, *setting_, 20, 9);
}

// A small network with a diffusion proposer, random weights, proposals on: the whole proposer
// path of NetworkPolicy (samples, projection, admission, second pass) without training.
std::string ProposerCheckpoint(const std::string& dir, const Setting& setting,
                               const std::string& name = "proposer.h5") {
  model::ModelConfig c;
  c.setting = setting.name;
  c.setting_definition = setting.Definition();
  c.dim = 16;
  c.embed_hidden = 16;
  c.ff_hidden = 32;
  c.value_hidden = 32;
  c.diffusion_samples = 8;
  c.diffusion_steps = 50;
  c.diffusion_sample_steps = 4;
  c.diffusion_layers = 2;
  c.diffusion_width = 32;
  c.diffusion_time_dim = 8;
  const model::ModelSpec spec = *model::ModelSpec::FromConfig(c);
  model::PolicyModel net(spec, setting, 1, false);
  model::Checkpoint ckpt;
  nlohmann::json j = nlohmann::json::object();
  ForEachModelConfigField(c, [&](const char* key, const auto& field) { j[key] = field; });
  ckpt.config_json = j.dump();
  ckpt.param_names = net.ParamNames();
  ckpt.param_rows = net.ParamRows();
  ckpt.param_cols = net.ParamCols();
  ckpt.params.resize(net.store().size());
  Rng init(5);
  net.Init(init, ckpt.params.data());
  ckpt.proposals_from_update = 0;
  const std::string path = dir + "/" + name;
  EXPECT_TRUE(model::SaveCheckpoint(path, ckpt).ok());
  return path;
}

TEST_F(BundleTest, WithAProposerTheDecisionsAreBitIdenticalToo) {
  const std::string ckpt = ProposerCheckpoint(*dir_, *setting_);
  StatusOr<Bundle> b = BundleFromCheckpoint(ckpt, *setting_, 2, 3);
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_TRUE(b->proposals);
  const std::string path = *dir_ + "/proposer-bundle.h5";
  ASSERT_TRUE(WriteBundle(path, *b).ok());
  {
    StatusOr<std::unique_ptr<Runtime>> rt = Runtime::Open(path);
    ASSERT_TRUE(rt.ok()) << rt.status().message();
    EXPECT_TRUE((*rt)->info().has_proposer);
    EXPECT_TRUE((*rt)->info().proposals);
  }
  int64_t proposals = 0;
  ExpectRuntimeMatchesEval(ckpt, path, *setting_, 6, 1, &proposals);
  // Some decisions chose a proposal (else this test would not cover the second pass's choice;
  // the random network does so in a few of its decisions).
  EXPECT_GT(proposals, 0);
  std::printf("proposal decisions in 6 episodes: %lld\n", static_cast<long long>(proposals));
}

// Diffusion only (scheme none): every placement is a proposal, and an item none of whose
// proposals is admitted ends the episode (Environment::EndWithoutLeaves), in the runtime exactly
// where eval ends it.
TEST_F(BundleTest, DiffusionOnlyEndsWhereEvalEnds) {
  Setting none = *setting_;
  ASSERT_TRUE(ApplyOverride(none, "scheme=none").ok());
  const std::string ckpt = ProposerCheckpoint(*dir_, none, "proposer-none.h5");
  StatusOr<Bundle> b = BundleFromCheckpoint(ckpt, none, 2, 3);
  ASSERT_TRUE(b.ok()) << b.status().message();
  const std::string path = *dir_ + "/proposer-none-bundle.h5";
  ASSERT_TRUE(WriteBundle(path, *b).ok());
  int64_t proposals = 0;
  int ended_early = 0;
  ExpectRuntimeMatchesEval(ckpt, path, none, 8, 1, &proposals, &ended_early);
  EXPECT_GT(proposals, 0);
  std::printf("diffusion only: %lld proposal decisions, %d of 8 episodes ended early\n",
              static_cast<long long>(proposals), ended_early);
  // The random network's proposals miss often: some episode ends on an unplaced item.
  EXPECT_GT(ended_early, 0);
}

TEST_F(BundleTest, CallsOutOfOrderAndBadItemsAreErrorsThatChangeNothing) {
  StatusOr<std::unique_ptr<Runtime>> rt_or = Runtime::Open(*path_);
  ASSERT_TRUE(rt_or.ok());
  Runtime& rt = **rt_or;
  const Item item{{3, 2, 1}, 1.0f};
  EXPECT_EQ(rt.Decide(item).status().code(), StatusCode::kFailedPrecondition);  // no Reset yet
  rt.Reset(11);
  EXPECT_EQ(rt.Observe(Placement{}).code(), StatusCode::kFailedPrecondition);  // nothing decided
  for (const Item& bad : {Item{{0, 2, 1}, 1.0f}, Item{{11, 11, 1}, 1.0f}, Item{{2, 2, 2}, NAN}}) {
    StatusOr<std::optional<Placement>> d = rt.Decide(bad);
    EXPECT_EQ(d.status().code(), StatusCode::kInvalidArgument);
    EXPECT_FALSE(rt.decision_pending());
  }
  StatusOr<std::optional<Placement>> d = rt.Decide({{3, 2, 1}, 0.0f});  // density 0: the setting's
  ASSERT_TRUE(d.ok() && d->has_value()) << d.status().message();
  EXPECT_EQ(rt.environment().current_item().density, setting_->items.density);
  EXPECT_EQ(rt.Decide(item).status().code(), StatusCode::kFailedPrecondition);  // d waits
  const Placement decided = **d;
  EXPECT_EQ(decided.orientation, OrientationOf({3, 2, 1}, decided.box.size(), 2));
  EXPECT_GE(decided.orientation, 0);
  // Infeasible observations name the reason and leave the decision waiting.
  struct Case {
    std::function<void(Placement&)> edit;
    const char* reason;
  };
  const Case cases[] = {
      {[](Placement& p) { p.box.z += 1; }, "not at the landing height"},
      {[](Placement& p) { p.box.x = 10 - p.box.l + 1; }, "outside the bin"},
      {[](Placement& p) { p.box.h = 2, p.orientation = -1; },
       "not the item in an allowed orientation"},
      {[](Placement& p) { p.orientation = 3; }, "is not allowed"},
      {[](Placement& p) { p.orientation = 1 - p.orientation; }, "gives sides"},
  };
  for (const Case& c : cases) {
    Placement p = decided;
    c.edit(p);
    const Status st = rt.Observe(p);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << c.reason;
    EXPECT_NE(st.message().find(c.reason), std::string::npos) << st.message();
    EXPECT_TRUE(rt.decision_pending());
    EXPECT_EQ(rt.environment().num_packed(), 0);
  }
  EXPECT_TRUE(rt.Observe(decided).ok());
  EXPECT_EQ(rt.Observe(decided).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(rt.environment().num_packed(), 1);
  // Play to the end of the container: afterwards Decide fails until Reset.
  const ItemSequence items = *GenerateSequence(*setting_, 4, 0);
  bool full = false;
  for (const Item& it : items) {
    StatusOr<std::optional<Placement>> next = rt.Decide(it);
    ASSERT_TRUE(next.ok());
    if (!next->has_value()) {
      full = true;
      break;
    }
    ASSERT_TRUE(rt.Observe(**next).ok());
  }
  ASSERT_TRUE(full);
  EXPECT_EQ(rt.Decide(item).status().code(), StatusCode::kFailedPrecondition);
  rt.Reset(11);
  EXPECT_TRUE(rt.Decide(item).ok());
}

TEST_F(BundleTest, AnotherFeasiblePlacementIsAdmittedLikeAnExplicitStep) {
  StatusOr<std::unique_ptr<Runtime>> rt_or = Runtime::Open(*path_);
  ASSERT_TRUE(rt_or.ok());
  Runtime& rt = **rt_or;
  // The reference: an Environment that is given the same items and placements directly.
  Environment ref(*setting_);
  const ItemSequence items = *GenerateSequence(*setting_, 2, 0);
  rt.Reset(3);
  ref.ResetOnline(3);
  int moved = 0;
  for (size_t i = 0; i < items.size(); ++i) {
    StatusOr<std::optional<Placement>> d = rt.Decide(items[i]);
    ASSERT_TRUE(d.ok());
    ASSERT_TRUE(ref.Arrive(items[i]).ok());
    ASSERT_EQ(d->has_value(), !ref.done());
    if (!d->has_value()) break;
    // Every other item goes to the last scheme candidate instead of the decided one.
    Placement made = **d;
    const CandidateSet& c = rt.environment().candidates();
    if (i % 2 == 1 && c.placement(c.n - 1) != made.box) {
      made.box = c.placement(c.n - 1);
      made.orientation = -1;
      ++moved;
    }
    ASSERT_TRUE(rt.Observe(made).ok());
    ASSERT_TRUE(ref.ApplyPlacement(made.box, true).ok());
    ASSERT_EQ(rt.environment().num_packed(), ref.num_packed());
  }
  EXPECT_GT(moved, 0);
  EXPECT_EQ(rt.environment().utilization(), ref.utilization());
  EXPECT_EQ(rt.environment().state().num_boxes(), ref.state().num_boxes());
}

}  // namespace
}  // namespace packtree::deploy
