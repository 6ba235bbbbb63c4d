// The trainer: same seed => the same run (log and parameters), whatever the thread count; a
// resumed run continues exactly like an uninterrupted one (also from either layout of a schema
// version 1 checkpoint); the config round-trips and rejects bad input with the field named; the
// run's parallel work stays in its own arena. Comparisons are exact (same code path, same summation
// order).
#include "train/trainer.h"

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "core/evaluate.h"
#include "model/checkpoint.h"
#include "model/network_policy.h"
#include "rollout/env_batch.h"
#include "tests/model/checkpoint_v1.h"
#include "tests/train/trainer_test_util.h"
#include "train/config.h"

namespace packtree::train {
namespace {

using model::Checkpoint;
using model::LoadCheckpoint;
using model::LoadNetworkPolicy;

using testing::Dir;
using testing::LogWithoutTimes;
using testing::RawBytes;
using testing::TinyConfig;

TEST(Trainer, SameSeedSameRun) {
  TrainOptions a, b;
  a.out_dir = Dir("a");
  b.out_dir = Dir("b");
  auto ra = Train(TinyConfig(), a);
  ASSERT_TRUE(ra.ok()) << ra.status().message();
  auto rb = Train(TinyConfig(), b);
  ASSERT_TRUE(rb.ok()) << rb.status().message();
  EXPECT_EQ(ra->last.updates, 6);
  EXPECT_EQ(LogWithoutTimes(ra->log_csv), LogWithoutTimes(rb->log_csv));
  auto ca = LoadCheckpoint(ra->last_checkpoint);
  auto cb = LoadCheckpoint(rb->last_checkpoint);
  ASSERT_TRUE(ca.ok() && cb.ok());
  EXPECT_EQ(ca->params, cb->params);
  // A different seed is a different run.
  TrainConfig other = TinyConfig();
  other.seed = 2;
  TrainOptions c;
  c.out_dir = Dir("c");
  auto rc = Train(other, c);
  ASSERT_TRUE(rc.ok());
  EXPECT_NE(LoadCheckpoint(rc->last_checkpoint)->params, ca->params);
}

TEST(Trainer, ResumeContinuesBitIdentically) {
  TrainConfig full = TinyConfig();
  TrainOptions o;
  o.out_dir = Dir("full");
  auto whole = Train(full, o);
  ASSERT_TRUE(whole.ok()) << whole.status().message();

  TrainConfig first = TinyConfig();
  first.steps = 8 * 8 * 4;  // stop after 4 updates (a checkpoint_last is written then)
  TrainOptions o1;
  o1.out_dir = Dir("part");
  auto part = Train(first, o1);
  ASSERT_TRUE(part.ok()) << part.status().message();
  // A run killed after its last checkpoint has logged rows the resume will redo.
  {
    std::ofstream log(part->log_csv, std::ios::app);
    log << "5,320,1.0,1.0,0.5,-1.000000,0.5,0,0,0,0,0\n";
  }
  TrainOptions o2;
  o2.out_dir = Dir("part");
  o2.resume = part->last_checkpoint;
  auto rest = Train(TinyConfig(), o2);
  ASSERT_TRUE(rest.ok()) << rest.status().message();
  EXPECT_EQ(rest->last.updates, 6);
  // The log covers the whole run once, updates 1..6, as the uninterrupted run's does.
  EXPECT_EQ(LogWithoutTimes(rest->log_csv), LogWithoutTimes(whole->log_csv));
  auto a = LoadCheckpoint(whole->last_checkpoint);
  auto b = LoadCheckpoint(rest->last_checkpoint);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->params, b->params);
  EXPECT_EQ(a->adam_m, b->adam_m);
  EXPECT_EQ(a->env_steps, b->env_steps);
  // The time split carries over: the resumed run's update time adds to the first part's.
  EXPECT_EQ(rest->last.split_since_seconds, 0);
  EXPECT_GT(rest->last.update_seconds, part->last.update_seconds);
  EXPECT_GT(rest->last.rollout_seconds, part->last.rollout_seconds);
  EXPECT_GE(rest->last.validation_seconds, part->last.validation_seconds);
}

TEST(Trainer, ResumeFromASchemaVersion1Checkpoint) {
  TrainConfig first = TinyConfig();
  first.steps = 8 * 8 * 4;
  TrainOptions o1;
  o1.out_dir = Dir("old");
  auto part = Train(first, o1);
  ASSERT_TRUE(part.ok()) << part.status().message();
  TrainOptions o0;
  o0.out_dir = Dir("whole_for_old");
  auto whole = Train(TinyConfig(), o0);
  ASSERT_TRUE(whole.ok()) << whole.status().message();
  // The second version 1 layout (with the time split) resumes exactly, split included.
  const std::string split_path = Dir("old") + "/version1_split.h5";
  std::filesystem::copy_file(part->last_checkpoint, split_path);
  ASSERT_TRUE(
      model::testing::RewriteAsVersion1(split_path, model::testing::Version1Layout::kTimeSplit)
          .ok());
  {
    TrainOptions o;
    o.out_dir = Dir("old_split");
    o.resume = split_path;
    auto rest = Train(TinyConfig(), o);
    ASSERT_TRUE(rest.ok()) << rest.status().message();
    EXPECT_EQ(LoadCheckpoint(rest->last_checkpoint)->params,
              LoadCheckpoint(whole->last_checkpoint)->params);
    EXPECT_EQ(rest->last.split_since_seconds, 0);
    EXPECT_GT(rest->last.update_seconds, part->last.update_seconds);
  }
  // The first layout ends its counters at the wall time; such a resume works and its split
  // counts from the resume point.
  const std::string old_path = Dir("old") + "/old_format.h5";
  std::filesystem::copy_file(part->last_checkpoint, old_path);
  ASSERT_TRUE(
      model::testing::RewriteAsVersion1(old_path, model::testing::Version1Layout::kWallTimeOnly)
          .ok());
  TrainOptions o2;
  o2.out_dir = Dir("old");
  o2.resume = old_path;
  auto rest = Train(TinyConfig(), o2);
  ASSERT_TRUE(rest.ok()) << rest.status().message();
  EXPECT_EQ(rest->last.updates, 6);
  EXPECT_DOUBLE_EQ(rest->last.split_since_seconds,
                   static_cast<int64_t>(part->last.wall_seconds * 1000.0) / 1000.0);
  // A resume already past its step budget runs nothing and reports the checkpoint's time.
  TrainConfig done = TinyConfig();
  done.steps = 8 * 8 * 4;
  TrainOptions o4;
  o4.out_dir = Dir("old");
  o4.resume = old_path;
  auto none = Train(done, o4);
  ASSERT_TRUE(none.ok()) << none.status().message();
  EXPECT_EQ(none->last.updates, 4);
  EXPECT_DOUBLE_EQ(none->last.wall_seconds, rest->last.split_since_seconds);
  EXPECT_GT(none->last.steps_per_second, 0);
  // Counters that fit neither layout are damage, named.
  const std::string bad_path = Dir("old") + "/bad_format.h5";
  std::filesystem::copy_file(part->last_checkpoint, bad_path);
  ASSERT_TRUE(
      model::testing::RewriteAsVersion1(bad_path, model::testing::Version1Layout::kWallTimeOnly, 6)
          .ok());
  TrainOptions o3;
  o3.out_dir = Dir("old");
  o3.resume = bad_path;
  auto bad = Train(TinyConfig(), o3);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("counters (schema version 1) hold 7 values after the "
                                        "slots"),
            std::string::npos)
      << bad.status().message();
}

// A config whose minibatches span several gradient chunks (kGradChunk = 64 transitions): 8 x 24
// = 192 transitions per iteration, minibatches of 160 (chunks of 64, 64, 32) and 32.
TrainConfig MultiChunkConfig() {
  TrainConfig c = TinyConfig();
  c.horizon = 24;
  c.minibatch = 160;
  c.steps = 8 * 24 * 3;  // 3 updates
  c.val_every = 1;
  c.lr_decay_begin = c.lr_decay_end = 0;
  return c;
}

// The house rule: the same seed and config give the same run with 1, 2 or N threads, bit for bit
// (parameters, optimizer moments, every logged number).
TEST(Trainer, ThreadCountDoesNotChangeTheRun) {
  for (const char* algorithm : {"ppo", "a2c"}) {
    SCOPED_TRACE(algorithm);
    std::string log1;
    Checkpoint c1;
    for (int threads :
         std::string(algorithm) == "ppo" ? std::vector<int>{1, 2, 3} : std::vector<int>{1, 2}) {
      SCOPED_TRACE(threads);
      TrainConfig c = MultiChunkConfig();
      c.algorithm = algorithm;
      c.threads = threads;
      TrainOptions o;
      o.out_dir = Dir(std::string("threads_") + algorithm + std::to_string(threads));
      auto r = Train(c, o);
      ASSERT_TRUE(r.ok()) << r.status().message();
      EXPECT_EQ(r->last.updates, 3);
      auto ck = LoadCheckpoint(r->last_checkpoint);
      ASSERT_TRUE(ck.ok()) << ck.status().message();
      const std::string log = LogWithoutTimes(r->log_csv);
      if (threads == 1) {
        log1 = log;
        c1 = *ck;
        continue;
      }
      EXPECT_EQ(log, log1);
      ASSERT_EQ(ck->params.size(), c1.params.size());
      EXPECT_EQ(std::memcmp(ck->params.data(), c1.params.data(), c1.params.size() * sizeof(float)),
                0);
      EXPECT_TRUE(RawBytes(ck->adam_m) == RawBytes(c1.adam_m));
      EXPECT_TRUE(RawBytes(ck->adam_v) == RawBytes(c1.adam_v));
      EXPECT_EQ(ck->slot_actions, c1.slot_actions);
      EXPECT_EQ(ck->best_validation, c1.best_validation);
    }
  }
}

// Train runs its parallel work in its own arena of `threads` threads: the progress callback (in
// the run's thread) sees that arena, and no process-wide limit is left behind.
TEST(Trainer, RunsInItsOwnArena) {
  const size_t before =
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  TrainConfig c = TinyConfig();
  c.steps = 8 * 8 * 2;
  c.threads = 1;
  std::vector<int> seen;
  TrainOptions o;
  o.out_dir = Dir("arena");
  o.on_progress = [&](const TrainProgress&) {
    seen.push_back(tbb::this_task_arena::max_concurrency());
  };
  auto r = Train(c, o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(seen, std::vector<int>({1, 1}));
  EXPECT_EQ(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism),
            before);
}

// What the arena relies on: EnvBatch's parallel loops called inside task_arena::execute run on
// that arena's threads only (one arena thread: every slot steps on the calling thread).
TEST(Trainer, EnvBatchLoopsStayInTheCallersArena) {
  struct Threads final : rollout::SlotVisitor {
    std::mutex mu;
    std::set<std::thread::id> ids;
    void BeforeStep(const Environment&, int32_t) override {
      std::lock_guard<std::mutex> lock(mu);
      ids.insert(std::this_thread::get_id());
    }
  } visitor;
  const Setting s = *NamedSetting("pct-s1");
  rollout::EnvBatchOptions eo;
  eo.batch_size = 64;
  eo.grain = 1;
  tbb::task_arena one(1);
  std::thread::id caller;
  one.execute([&] {
    caller = std::this_thread::get_id();
    rollout::EnvBatch batch(s, eo);
    ASSERT_TRUE(batch.Reset().ok());
    std::vector<int32_t> actions(64, 0);
    for (int k = 0; k < 5; ++k) ASSERT_TRUE(batch.Step(actions.data(), &visitor).ok());
  });
  EXPECT_EQ(visitor.ids, std::set<std::thread::id>({caller}));
}

TEST(Trainer, CheckpointPlaysAsAPolicy) {
  TrainOptions o;
  o.out_dir = Dir("policy");
  auto r = Train(TinyConfig(), o);
  ASSERT_TRUE(r.ok());
  const Setting s = *NamedSetting("pct-s1");
  auto policy = LoadNetworkPolicy(r->best_checkpoint, s);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  Environment env(s);
  auto ep = RunEpisode(env, **policy, *GenerateSequence(s, 1, 0), 1, true);
  ASSERT_TRUE(ep.ok());
  EXPECT_GT(ep->num_packed, 5);
  // Greedy: the same episode twice gives the same placements.
  auto again = RunEpisode(env, **policy, *GenerateSequence(s, 1, 0), 1, true);
  EXPECT_EQ(ep->placements, again->placements);
}

// Integer fields: out-of-range, fractional and negative-into-unsigned values are refused (found by
// the train_config fuzz target: a double cast to int32 is undefined behaviour), integral doubles
// are accepted, and a number beyond double range is a JSON error, not an escaping exception.
TEST(TrainConfig, IntegerFieldsAreRangeChecked) {
  auto message = [](const std::string& text) {
    return TrainConfig::FromJson(text, "f.json").status().message();
  };
  EXPECT_EQ(message(R"({"epochs": 1e300})"), "f.json: field 'epochs' is out of range (1e+300)");
  EXPECT_EQ(message(R"({"epochs": 4294967297})"),
            "f.json: field 'epochs' is out of range (4294967297)");
  EXPECT_EQ(message(R"({"epochs": 2.5})"), "f.json: field 'epochs' is out of range (2.5)");
  EXPECT_EQ(message(R"({"seed": -1})"), "f.json: field 'seed' is out of range (-1)");
  EXPECT_NE(message(R"({"steps": 1e999})").find("f.json: invalid JSON"), std::string::npos);
  StatusOr<TrainConfig> c = TrainConfig::FromJson(R"({"steps": 2e6, "epochs": -3})", "f.json");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->steps, 2000000);
  EXPECT_EQ(c->epochs, -3);  // in range for the type; Validate() refuses it
  EXPECT_FALSE(c->Validate().ok());
  TrainConfig d;
  EXPECT_EQ(d.Apply("horizon=1e12").message(), "config key 'horizon': 1e12 is out of range");
  EXPECT_TRUE(d.Apply("steps=3e6").ok());
  EXPECT_EQ(d.steps, 3000000);
}

TEST(TrainConfig, LearningRateDecaysLinearlyOverSteps) {
  TrainConfig c;
  c.learning_rate = 1e-3;
  EXPECT_EQ(c.LearningRateAt(0), 1e-3);  // no decay by default
  EXPECT_EQ(c.LearningRateAt(int64_t{1} << 40), 1e-3);
  c.lr_decay_begin = 1000;
  c.lr_decay_end = 3000;
  c.lr_final_fraction = 0.2;
  EXPECT_EQ(c.LearningRateAt(0), 1e-3);
  EXPECT_EQ(c.LearningRateAt(1000), 1e-3);
  EXPECT_NEAR(c.LearningRateAt(2000), 0.6e-3, 1e-15);  // half way: 1 - 0.5 * 0.8
  EXPECT_NEAR(c.LearningRateAt(3000), 0.2e-3, 1e-15);
  EXPECT_NEAR(c.LearningRateAt(100000), 0.2e-3, 1e-15);
  EXPECT_TRUE(c.Validate().ok());
  c.lr_decay_end = 1000;
  EXPECT_NE(c.Validate().message().find("lr_decay_end"), std::string::npos);
  c.lr_decay_end = 3000;
  c.lr_final_fraction = 1.5;
  EXPECT_NE(c.Validate().message().find("lr_final_fraction"), std::string::npos);
}

TEST(Trainer, TheLearningRateScheduleChangesTheRun) {
  TrainConfig constant = TinyConfig();
  constant.lr_decay_end = 0;
  TrainOptions a, b;
  a.out_dir = Dir("lr_constant");
  b.out_dir = Dir("lr_decay");
  auto ra = Train(constant, a);
  auto rb = Train(TinyConfig(), b);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_NE(LoadCheckpoint(ra->last_checkpoint)->params,
            LoadCheckpoint(rb->last_checkpoint)->params);
}

// init_policy: a run starts from another run's parameters (fine-tuning), with a fresh optimiser;
// a file with other shapes is refused naming the tensor, a missing file naming the path.
TEST(Trainer, InitPolicyStartsFromAnotherRunsParameters) {
  TrainOptions o;
  o.out_dir = Dir("init_source");
  auto source = Train(TinyConfig(), o);
  ASSERT_TRUE(source.ok()) << source.status().message();
  const std::vector<float> trained = LoadCheckpoint(source->last_checkpoint)->params;
  // One update at a negligible learning rate: the parameters stay where init_policy put them.
  auto one_update_from = [&](TrainConfig c, const std::string& dir, bool init = true) {
    c.init_policy = init ? source->last_checkpoint : std::string();
    c.steps = 64;
    c.learning_rate = 1e-12;
    c.lr_decay_begin = c.lr_decay_end = 0;
    TrainOptions o;
    o.out_dir = Dir(dir);
    return Train(c, o);
  };
  TrainConfig tune = TinyConfig();
  tune.seed = 7;  // another initialisation, which init_policy replaces
  auto tuned = one_update_from(tune, "init_tuned");
  ASSERT_TRUE(tuned.ok()) << tuned.status().message();
  auto c = LoadCheckpoint(tuned->last_checkpoint);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->params.size(), trained.size());
  double max_diff = 0;
  for (size_t i = 0; i < trained.size(); ++i)
    max_diff = std::max(max_diff, static_cast<double>(std::fabs(c->params[i] - trained[i])));
  EXPECT_LT(max_diff, 1e-6);
  EXPECT_EQ(c->updates, 1);  // the counters start fresh
  EXPECT_NE(c->config_json.find(source->last_checkpoint), std::string::npos);
  // The same run without init_policy starts elsewhere.
  auto fresh = one_update_from(tune, "init_fresh", /*init=*/false);
  ASSERT_TRUE(fresh.ok());
  EXPECT_NE(LoadCheckpoint(fresh->last_checkpoint)->params, c->params);
  // Other widths: refused, naming the file and a tensor.
  TrainConfig wide = TinyConfig();
  wide.dim = 32;
  wide.init_policy = source->last_checkpoint;
  TrainOptions w;
  w.out_dir = Dir("init_wide");
  auto refused = Train(wide, w);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find(source->last_checkpoint + ": tensor '"),
            std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find("this network's is"), std::string::npos);
  // A proposer network from this EMS-only policy: every policy tensor as in the file, the origin
  // feature's row of the candidate embedding zero, the denoiser fresh.
  TrainConfig proposer = TinyConfig();
  proposer.diffusion_samples = 4;
  proposer.diffusion_steps = 20;
  proposer.diffusion_sample_steps = 4;
  proposer.diffusion_width = 16;
  auto with_proposer = one_update_from(proposer, "init_proposer");
  ASSERT_TRUE(with_proposer.ok()) << with_proposer.status().message();
  auto pc = LoadCheckpoint(with_proposer->last_checkpoint);
  auto sc = LoadCheckpoint(source->last_checkpoint);
  ASSERT_TRUE(pc.ok() && sc.ok());
  int64_t offset = 0, source_offset = 0;
  std::map<std::string, std::pair<int64_t, int64_t>> at;  // name -> (offset, size) in sc
  for (size_t i = 0; i < sc->param_names.size(); ++i) {
    const int64_t n = int64_t{sc->param_rows[i]} * sc->param_cols[i];
    at[sc->param_names[i]] = {source_offset, n};
    source_offset += n;
  }
  int denoiser_tensors = 0;
  for (size_t i = 0; i < pc->param_names.size(); ++i) {
    const std::string& name = pc->param_names[i];
    const int64_t n = int64_t{pc->param_rows[i]} * pc->param_cols[i];
    if (name.rfind("denoiser.", 0) == 0) {
      ++denoiser_tensors;
    } else {
      ASSERT_TRUE(at.count(name)) << name;
      const auto [src, size] = at[name];
      for (int64_t j = 0; j < n; ++j) {
        const float want = j < size ? sc->params[src + j] : 0.0f;  // the origin row: zero
        ASSERT_NEAR(pc->params[offset + j], want, 1e-6) << name << " [" << j << "]";
      }
      if (n != size) {
        EXPECT_EQ(name, "policy.embed.type1.0.w");
      }
    }
    offset += n;
  }
  EXPECT_GT(denoiser_tensors, 0);
  TrainConfig missing = TinyConfig();
  missing.init_policy = Dir("no_such") + ".h5";
  TrainOptions m;
  m.out_dir = Dir("init_missing");
  auto absent = Train(missing, m);
  ASSERT_FALSE(absent.ok());
  EXPECT_NE(absent.status().message().find("no_such"), std::string::npos);
}

TEST(TrainConfig, JsonRoundTripAndErrors) {
  TrainConfig c = TinyConfig();
  ASSERT_TRUE(c.Apply("learning_rate=0.001").ok());
  ASSERT_TRUE(c.Apply("setting.capacity.max_candidates=50").ok());
  auto back = TrainConfig::FromJson(c.ToJson(), "test");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->ToJson(), c.ToJson());
  EXPECT_EQ(back->ResolveSetting()->capacity.max_candidates, 50);
  EXPECT_NE(c.Apply("nonsense=1").message().find("unknown key 'nonsense'"), std::string::npos);
  EXPECT_NE(c.Apply("epochs=abc").message().find("epochs"), std::string::npos);
  EXPECT_NE(TrainConfig::FromJson("{\"epochs\": \"x\"}", "f.json")
                .status()
                .message()
                .find("f.json: field 'epochs' has the wrong type"),
            std::string::npos);
  EXPECT_NE(TrainConfig::FromJson("{\"epochz\": 1}", "f.json")
                .status()
                .message()
                .find("unknown field 'epochz'"),
            std::string::npos);
  EXPECT_NE(TrainConfig::FromJson("{", "f.json").status().message().find("f.json: invalid JSON"),
            std::string::npos);
  TrainConfig bad = TinyConfig();
  bad.num_envs = 0;
  EXPECT_NE(bad.Validate().message().find("num_envs"), std::string::npos);
}

}  // namespace
}  // namespace packtree::train
