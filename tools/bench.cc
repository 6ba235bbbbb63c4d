// `packtree bench env`: environment steps per second of EnvBatch with a random valid-candidate
// policy, and memory per episode (accounted bytes and the measured resident-set growth).
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "core/item_source.h"
#include "core/random.h"
#include "kernels/kernel_path.h"
#include "model/network_policy.h"
#include "model/policy_model.h"
#include "rollout/batch_policy.h"
#include "rollout/env_batch.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {

namespace {

int64_t ResidentBytes() {
  std::ifstream in("/proc/self/statm");
  int64_t size = 0, resident = 0;
  in >> size >> resident;
  return resident * static_cast<int64_t>(sysconf(_SC_PAGESIZE));
}

struct BenchEnvOptions {
  std::string setting = "pct-s2";
  std::vector<std::string> overrides;
  int32_t batch = 4096;
  int threads = 0;
  double seconds = 3.0;
  bool json = false;
  bool no_obs = false;
  bool by_boxes = false;
};

int BenchEnvInArena(const BenchEnvOptions& o, int threads) {
  StatusOr<Setting> s = ResolveSetting(o.setting, o.overrides);
  if (!s.ok()) return Fail(s.status());
  if (o.batch <= 0) return Fail(InvalidArgument("--batch must be positive"));
  using Clock = std::chrono::steady_clock;

  if (o.by_boxes) {  // one environment, serial: mean step time against the number of placed boxes
    Environment env(*s);
    std::map<int, std::pair<double, int64_t>> buckets;
    Rng rng(3);
    const auto end = Clock::now() + std::chrono::duration<double>(o.seconds);
    for (uint64_t k = 0; Clock::now() < end; ++k) {
      StatusOr<ItemSequence> items = GenerateSequence(*s, 1, k);
      if (!items.ok()) return Fail(items.status());
      if (Status st = env.Reset(*items, k); !st.ok()) return Fail(st);
      while (!env.done()) {
        const int boxes = env.num_packed();
        const auto t0 = Clock::now();
        auto r = env.Step(static_cast<int32_t>(rng.Below(env.candidates().n)));
        const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
        if (!r.ok()) return Fail(r.status());
        auto& bucket = buckets[boxes / 5 * 5];
        bucket.first += dt;
        ++bucket.second;
      }
    }
    nlohmann::json rows = nlohmann::json::array();
    if (!o.json) std::printf("%-10s %10s %12s\n", "boxes", "steps", "us/step");
    for (const auto& [b, v] : buckets) {
      if (o.json) {
        rows.push_back(
            {{"boxes_from", b}, {"steps", v.second}, {"us_per_step", 1e6 * v.first / v.second}});
      } else {
        std::printf("%3d-%-6d %10lld %12.2f\n", b, b + 4, static_cast<long long>(v.second),
                    1e6 * v.first / v.second);
      }
    }
    if (o.json)
      std::printf("%s\n",
                  nlohmann::json({{"setting", s->name}, {"by_boxes", rows}}).dump().c_str());
    return 0;
  }

  rollout::EnvBatchOptions eo;
  eo.batch_size = o.batch;
  eo.seed = 1;
  eo.write_observations = !o.no_obs;
  const int64_t rss0 = ResidentBytes();
  rollout::EnvBatch batch(*s, eo);
  if (Status st = batch.Reset(); !st.ok()) return Fail(st);
  rollout::RandomBatchPolicy policy(7);
  std::vector<int32_t> actions(o.batch);
  // Warm up: reach steady-state episodes (and fault in every page) before timing.
  for (int k = 0; k < 40; ++k) {
    if (Status st = policy.Act(batch, actions.data()); !st.ok()) return Fail(st);
    if (Status st = batch.Step(actions.data()); !st.ok()) return Fail(st);
  }
  const int64_t rss1 = ResidentBytes();
  (void)batch.TakeFinished();
  int64_t steps = 0;
  const auto t0 = Clock::now();
  double elapsed = 0;
  while (elapsed < o.seconds) {
    if (Status st = policy.Act(batch, actions.data()); !st.ok()) return Fail(st);
    if (Status st = batch.Step(actions.data()); !st.ok()) return Fail(st);
    steps += o.batch;
    elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  const auto finished = batch.TakeFinished();
  double uti = 0;
  for (const auto& f : finished) uti += f.utilization;
  const double rate = steps / elapsed;
  const double measured_kib = static_cast<double>(rss1 - rss0) / o.batch / 1024.0;
  const double accounted_kib = batch.MemoryBytesPerEpisode() / 1024.0;
  if (o.json) {
    nlohmann::json j = {{"setting", s->name},
                        {"batch", o.batch},
                        {"threads", threads},
                        {"observations", !o.no_obs},
                        {"steps", steps},
                        {"seconds", elapsed},
                        {"steps_per_s", rate},
                        {"episodes_finished", finished.size()},
                        {"mean_utilization", finished.empty() ? 0.0 : uti / finished.size()},
                        {"memory_per_episode_kib_measured", measured_kib},
                        {"memory_per_episode_kib_accounted", accounted_kib}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-10s %7s %7s %12s %10s %12s %12s\n", "setting", "batch", "threads", "steps/s",
                "episodes", "KiB/ep(rss)", "KiB/ep(own)");
    std::printf("%-10s %7d %7d %12.0f %10zu %12.1f %12.1f\n", s->name.c_str(), o.batch, threads,
                rate, finished.size(), measured_kib, accounted_kib);
  }
  return 0;
}

struct BenchPolicyOptions {
  std::string setting = "pct-s1";
  int32_t batch = 64;
  int threads = 1;
  int warm_steps = 25;
  double seconds = 3.0;
  std::string encoder = "sw-gan";
  bool backward = false;
  bool json = false;
};

// Forward passes of the policy network (model::ModelConfig defaults: 64 features, one SW-GAN layer,
// or --encoder) on real mid-episode states; threads split the batch outside the kernels. With
// --backward, training steps instead: forward keeping the activations, then backward of fixed
// log-probability and value gradients into a per-thread gradient buffer (samples/s).
int BenchPolicyInArena(const BenchPolicyOptions& o) {
  StatusOr<Setting> s = ResolveSetting(o.setting, {});
  if (!s.ok()) return Fail(s.status());
  rollout::EnvBatchOptions eo;
  eo.batch_size = o.batch;
  rollout::EnvBatch batch(*s, eo);
  if (Status st = batch.Reset(); !st.ok()) return Fail(st);
  rollout::RandomBatchPolicy random(3);
  std::vector<int32_t> actions(o.batch);
  for (int k = 0; k < o.warm_steps; ++k) {  // reach mid-episode states
    (void)random.Act(batch, actions.data());
    if (Status st = batch.Step(actions.data()); !st.ok()) return Fail(st);
  }
  model::ModelConfig config;  // the defaults of packtree train, with --encoder
  config.encoder = o.encoder;
  StatusOr<model::ModelSpec> spec = model::ModelSpec::FromConfig(config);
  if (!spec.ok()) return Fail(spec.status());
  const int parts = std::min<int>(o.threads, o.batch);
  const int32_t per = (o.batch + parts - 1) / parts;
  std::vector<std::unique_ptr<model::PolicyModel>> models;
  std::vector<model::BatchObservation> obs(parts);
  std::vector<std::vector<float>> log_probs(parts), values(parts);
  int64_t nodes = 0, cands = 0;
  for (int p = 0; p < parts; ++p) {
    const int32_t b0 = p * per, n = std::max(0, std::min(per, o.batch - b0));
    models.push_back(std::make_unique<model::PolicyModel>(*spec, *s, std::max(n, 1), o.backward));
    model::AllocateObservation(std::max(n, 1), s->capacity.max_items, s->capacity.max_candidates,
                               &obs[p]);
    std::vector<int32_t> nb(n), nc(n);
    for (int32_t i = 0; i < n; ++i) {
      nb[i] = batch.env(b0 + i).num_packed();
      nc[i] = batch.env(b0 + i).candidates().n;
    }
    model::LayoutObservation(n, nb.data(), nc.data(), &obs[p]);
    for (int32_t i = 0; i < n; ++i)
      model::WriteStateRows(s->bin, i, model::View(batch.env(b0 + i)), &obs[p]);
    nodes += obs[p].num_nodes;
    cands += obs[p].num_candidates;
    log_probs[p].resize(std::max(obs[p].num_candidates, 1));
    values[p].resize(std::max(n, 1));
  }
  // Backward inputs: a fixed gradient on every log-probability and value.
  std::vector<float> dlogp(s->capacity.max_candidates * static_cast<size_t>(per), 0.01f),
      dvalues(per, 0.5f);
  Rng init(1);
  models[0]->Init(init, models[0]->store().data());
  const float* params = models[0]->store().data();
  using Clock = std::chrono::steady_clock;
  int64_t decisions = 0;
  const auto t0 = Clock::now();
  double elapsed = 0;
  while (elapsed < o.seconds) {
    tbb::parallel_for(0, parts, [&](int p) {
      if (obs[p].num_states == 0) return;
      models[p]->Forward(params, obs[p], log_probs[p].data(), values[p].data(), o.backward);
      if (o.backward) {
        models[p]->store().ZeroGrad();
        models[p]->Backward(params, models[p]->store().grad(), dlogp.data(), dvalues.data());
      }
    });
    decisions += o.batch;
    elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  const double rate = decisions / elapsed;
  if (o.json) {
    nlohmann::json j = {{"setting", s->name},
                        {"batch", o.batch},
                        {"threads", o.threads},
                        {"encoder", o.encoder},
                        {"backward", o.backward},
                        {o.backward ? "samples_per_s" : "decisions_per_s", rate},
                        {"mean_nodes", static_cast<double>(nodes) / o.batch},
                        {"mean_candidates", static_cast<double>(cands) / o.batch},
                        {"parameters", models[0]->store().size()},
                        {"isa", kernels::IsaName()}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-8s %-9s %7s %7s %14s %11s %11s %-8s\n", "setting", "encoder", "batch", "threads",
                o.backward ? "samples/s" : "decisions/s", "nodes/state", "cands/state", "isa");
    std::printf("%-8s %-9s %7d %7d %14.0f %11.1f %11.1f %-8s\n", s->name.c_str(), o.encoder.c_str(),
                o.batch, o.threads, rate, static_cast<double>(nodes) / o.batch,
                static_cast<double>(cands) / o.batch, kernels::IsaName());
  }
  return 0;
}

struct BenchDecideOptions {
  std::string setting = "pct-s1";
  int32_t proposals = 0;  // diffusion_samples (0: no proposer)
  int32_t sample_steps = 10;
  int32_t width = 128;
  int32_t episodes = 20;
  bool json = false;
};

// Single decisions as `packtree eval` and a robot make them (model::NetworkPolicy::Decide on one
// state, one core): the network with the training defaults and random parameters, optionally with
// the diffusion proposer (first pass, DDIM sampling, projection, admission, second pass), over
// whole episodes of generated sequences. Reports the latency distribution per decision.
int BenchDecide(const BenchDecideOptions& o) {
  model::ModelConfig config;
  config.setting = o.setting;
  config.diffusion_samples = o.proposals;
  config.diffusion_sample_steps = o.sample_steps;
  config.diffusion_width = o.width;
  StatusOr<model::ModelSpec> spec = model::ModelSpec::FromConfig(config);
  if (!spec.ok()) return Fail(spec.status());
  StatusOr<Setting> s = config.ResolveSetting();
  if (!s.ok()) return Fail(s.status());
  model::PolicyModel probe(*spec, *s, 1, false);
  auto params = std::make_shared<std::vector<float>>(probe.store().size());
  Rng init(1);
  probe.Init(init, params->data());
  model::NetworkPolicy policy(*spec, *s, params, "bench", /*proposals=*/true);
  using Clock = std::chrono::steady_clock;
  std::vector<double> us;
  Environment env(*s);
  for (int32_t k = 0; k < o.episodes; ++k) {
    StatusOr<ItemSequence> items = GenerateSequence(*s, 1, static_cast<uint64_t>(k));
    if (!items.ok()) return Fail(items.status());
    if (Status st = env.Reset(*items, TestEpisodeSeed(1, k)); !st.ok()) return Fail(st);
    Rng rng(TestEpisodeSeed(1, k), 1);
    while (!env.done()) {
      const auto t0 = Clock::now();
      const Decision d = policy.Decide(env, rng);
      us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
      StatusOr<StepResult> r =
          d.candidate >= 0 ? env.Step(d.candidate) : env.StepPlacement(d.placement);
      if (!r.ok()) return Fail(r.status());
    }
  }
  std::sort(us.begin(), us.end());
  const auto pct = [&](double q) {
    return us[std::min(us.size() - 1, static_cast<size_t>(q * (us.size() - 1) + 0.5))];
  };
  double mean = 0;
  for (double v : us) mean += v;
  mean /= static_cast<double>(us.size());
  if (o.json) {
    nlohmann::json j = {
        {"setting", s->name},       {"proposals", o.proposals}, {"sample_steps", o.sample_steps},
        {"width", o.width},         {"decisions", us.size()},   {"mean_us", mean},
        {"p50_us", pct(0.5)},       {"p99_us", pct(0.99)},      {"max_us", us.back()},
        {"isa", kernels::IsaName()}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-8s %9s %6s %6s %10s %9s %9s %9s %-8s\n", "setting", "proposals", "ddim", "width",
                "decisions", "mean_us", "p50_us", "p99_us", "isa");
    std::printf("%-8s %9d %6d %6d %10zu %9.1f %9.1f %9.1f %-8s\n", s->name.c_str(), o.proposals,
                o.sample_steps, o.width, us.size(), mean, pct(0.5), pct(0.99), kernels::IsaName());
  }
  return 0;
}

// The benchmark bodies run inside a task_arena of the requested threads, as the trainer does,
// not under a process-wide global_control.
int RunBenchEnv(const BenchEnvOptions& o) {
  const int threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  tbb::task_arena arena(threads);
  return arena.execute([&] { return BenchEnvInArena(o, threads); });
}

int RunBenchPolicy(const BenchPolicyOptions& o) {
  if (o.batch <= 0 || o.threads <= 0)
    return Fail(InvalidArgument("--batch and --threads must be positive"));
  tbb::task_arena arena(o.threads);
  return arena.execute([&] { return BenchPolicyInArena(o); });
}

}  // namespace

void AddBenchCommand(CLI::App& app, std::function<int()>& run) {
  auto* bench = app.add_subcommand("bench", "Speed and memory measurements");
  bench->require_subcommand(1);
  auto* cmd =
      bench->add_subcommand("env", "Environment steps/s of the batched engine (random policy)");
  auto o = std::make_shared<BenchEnvOptions>();
  cmd->add_option("--setting", o->setting, "Named setting")->default_val("pct-s2");
  cmd->add_option("--set", o->overrides, "Setting override key=value (repeatable)");
  cmd->add_option("--batch", o->batch, "Episodes stepped together (B)")->default_val(4096);
  cmd->add_option("--threads", o->threads, "Worker threads (0: all cores)")->default_val(0);
  cmd->add_option("--seconds", o->seconds, "Measurement time")->default_val(3.0);
  cmd->add_flag("--no-obs", o->no_obs, "Do not write the observation tensors");
  cmd->add_flag("--by-boxes", o->by_boxes,
                "One serial environment: step time against the number of placed boxes");
  cmd->add_flag("--json", o->json, "One JSON object (steps_per_s is the measured rate)");
  cmd->callback([o, &run] { run = [o] { return RunBenchEnv(*o); }; });

  auto* pol =
      bench->add_subcommand("policy", "Policy-network forward (or training) passes per second");
  auto p = std::make_shared<BenchPolicyOptions>();
  pol->add_option("--setting", p->setting, "Named setting (mid-episode states of it)")
      ->default_val("pct-s1");
  pol->add_option("--batch", p->batch, "States per forward")->default_val(64);
  pol->add_option("--threads", p->threads, "Threads splitting the batch")->default_val(1);
  pol->add_option("--seconds", p->seconds, "Measurement time")->default_val(3.0);
  pol->add_option("--warm-steps", p->warm_steps, "Random steps before measuring")->default_val(25);
  pol->add_option("--encoder", p->encoder, "sw-gan, gat or reference")->default_val("sw-gan");
  pol->add_flag("--backward", p->backward,
                "Forward + backward training steps (samples/s) instead of forward passes");
  pol->add_flag("--json", p->json,
                "One JSON object (decisions_per_s, or samples_per_s with --backward)");
  pol->callback([p, &run] { run = [p] { return RunBenchPolicy(*p); }; });

  auto* dec = bench->add_subcommand(
      "decide",
      "Latency of single greedy decisions (one state, one core), optionally with the "
      "diffusion proposer");
  auto d = std::make_shared<BenchDecideOptions>();
  dec->add_option("--setting", d->setting, "Named setting")->default_val("pct-s1");
  dec->add_option("--proposals", d->proposals, "diffusion_samples (0: no proposer)")
      ->default_val(0);
  dec->add_option("--sample-steps", d->sample_steps, "DDIM steps (0: ancestral, all T)")
      ->default_val(10);
  dec->add_option("--width", d->width, "diffusion_width")->default_val(128);
  dec->add_option("--episodes", d->episodes, "Generated episodes played")->default_val(20);
  dec->add_flag("--json", d->json, "One JSON object");
  dec->callback([d, &run] {
    run = [d] {
      tbb::task_arena arena(1);
      return arena.execute([&] { return BenchDecide(*d); });
    };
  });
  AddBenchAllReduceCommand(*bench, run);
}

}  // namespace packtree::cli
