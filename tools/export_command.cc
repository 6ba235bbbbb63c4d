// `packtree export` (a checkpoint -> a robot bundle) and `packtree bundle check|bench`
// (docs/deploy_runtime.md). Built when deploy/runtime is (PACKTREE_HAVE_DEPLOY_RUNTIME).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/formats.h"
#include "core/item_source.h"
#include "core/random.h"
#include "deploy/runtime/bundle.h"
#include "deploy/runtime/runtime.h"
#include "model/checkpoint.h"
#include "model/model_spec.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {
namespace {

struct ExportOptions {
  std::string checkpoint, out, setting;
  std::vector<std::string> overrides;
  int golden_episodes = 4;
  uint64_t golden_seed = 1;
};

struct BundleOptions {
  std::string bundle, dump;
  int64_t episodes = 200;
  uint64_t seed = 1;
  bool json = false;
};

// The setting to export for: --setting with --set, or the checkpoint's training setting (its
// name and overrides) with --set after them.
StatusOr<Setting> ExportSetting(const ExportOptions& o) {
  if (!o.setting.empty()) return ResolveSetting(o.setting, o.overrides);
  PACKTREE_ASSIGN_OR_RETURN(model::Checkpoint ckpt, model::LoadCheckpoint(o.checkpoint));
  PACKTREE_ASSIGN_OR_RETURN(model::ModelConfig config,
                            model::ModelConfig::FromJson(ckpt.config_json, o.checkpoint));
  std::vector<std::string> overrides = config.setting_overrides;
  overrides.insert(overrides.end(), o.overrides.begin(), o.overrides.end());
  return ResolveSetting(config.setting, overrides);
}

int RunExport(const ExportOptions& o) {
  StatusOr<Setting> setting = ExportSetting(o);
  if (!setting.ok()) return Fail(setting.status());
  std::vector<std::string> notes;
  StatusOr<deploy::Bundle> bundle = deploy::BundleFromCheckpoint(
      o.checkpoint, *setting, o.golden_episodes, o.golden_seed, &notes);
  if (!bundle.ok()) return Fail(bundle.status());
  for (const std::string& note : notes) std::fprintf(stderr, "packtree: note: %s\n", note.c_str());
  Status written = deploy::WriteBundle(o.out, *bundle);
  if (!written.ok()) return Fail(written);
  // The runtime's own check: a bundle that does not open is not left behind.
  StatusOr<std::unique_ptr<deploy::Runtime>> rt = deploy::Runtime::Open(o.out);
  if (!rt.ok()) {
    std::remove(o.out.c_str());
    return Fail(Status(rt.status().code(), rt.status().message() + " (removed)"));
  }
  const deploy::BundleInfo& i = (*rt)->info();
  std::printf("wrote %s: %s (%s), %s, %d golden episodes (%lld decisions), sha256 %s\n",
              o.out.c_str(), i.setting_name.c_str(), i.setting_definition.c_str(),
              i.has_proposer ? (i.proposals ? "with proposals" : "proposer off") : "no proposer",
              i.golden_episodes, static_cast<long long>(i.golden_decisions), i.sha256.c_str());
  return 0;
}

int RunCheck(const BundleOptions& o) {
  StatusOr<std::unique_ptr<deploy::Runtime>> rt = deploy::Runtime::Open(o.bundle);
  if (!rt.ok()) return Fail(rt.status());
  const deploy::BundleInfo& i = (*rt)->info();
  std::printf(
      "OK %s: %s (%s), schema %d, %d golden episodes (%lld decisions) reproduced, "
      "sha256 %s\n",
      o.bundle.c_str(), i.setting_name.c_str(), i.setting_definition.c_str(), i.schema_version,
      i.golden_episodes, static_cast<long long>(i.golden_decisions), i.sha256.c_str());
  return 0;
}

// Percentiles of latency samples (microseconds): p is the smallest sample with at least that
// share of the samples at or below it.
struct Latency {
  double p50 = 0, p99 = 0, max = 0, mean = 0;
};
Latency Summarize(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto quantile = [&](double q) {
    const size_t rank = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::max<size_t>(rank, 1) - 1];
  };
  Latency l;
  for (double x : v) l.mean += x;
  l.mean /= static_cast<double>(v.size());
  l.p50 = quantile(0.5);
  l.p99 = quantile(0.99);
  l.max = v.back();
  return l;
}

// The CPU time this thread has used, in microseconds (time spent preempted by other processes
// does not count, unlike the wall clock).
double ThreadCpuMicros() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e6 + static_cast<double>(t.tv_nsec) * 1e-3;
}

int RunBench(const BundleOptions& o) {
  if (o.episodes <= 0) return Fail(InvalidArgument("--episodes must be positive"));
  StatusOr<std::unique_ptr<deploy::Runtime>> rt_or = deploy::Runtime::Open(o.bundle);
  if (!rt_or.ok()) return Fail(rt_or.status());
  deploy::Runtime& rt = **rt_or;
  using Clock = std::chrono::steady_clock;
  // (decisions) one Decide each (candidates, network, proposals): wall clock and thread CPU time.
  std::vector<double> wall, cpu;
  int64_t proposals = 0;
  PlacementFile placements;  // --dump: eval --dump's file for the same sequences and seed
  for (int64_t k = 0; k < o.episodes; ++k) {
    placements.ids.push_back(k);
    placements.placements.emplace_back();
    StatusOr<ItemSequence> items = GenerateSequence(rt.setting(), o.seed, k);
    if (!items.ok()) return Fail(items.status());
    rt.Reset(TestEpisodeSeed(o.seed, k));
    for (const Item& item : *items) {
      const double c0 = ThreadCpuMicros();
      const auto t0 = Clock::now();
      StatusOr<std::optional<deploy::Placement>> d = rt.Decide(item);
      const auto t1 = Clock::now();
      cpu.push_back(ThreadCpuMicros() - c0);
      wall.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      if (!d.ok()) return Fail(d.status());
      if (!d->has_value()) break;
      proposals += (*d)->from_proposal;
      placements.placements.back().push_back((*d)->box);
      Status st = rt.Observe(**d);
      if (!st.ok()) return Fail(st);
    }
  }
  if (!o.dump.empty()) {
    Status st = WritePlacementsCsv(o.dump, placements);
    if (!st.ok()) return Fail(st);
  }
  const Latency w = Summarize(wall), c = Summarize(cpu);
  const deploy::BundleInfo& i = rt.info();
  if (o.json) {
    const auto obj = [](const Latency& l) {
      return nlohmann::json{
          {"p50_us", l.p50}, {"p99_us", l.p99}, {"max_us", l.max}, {"mean_us", l.mean}};
    };
    nlohmann::json j = {{"bundle", o.bundle},
                        {"setting", i.setting_name},
                        {"proposals", i.proposals},
                        {"episodes", o.episodes},
                        {"seed", o.seed},
                        {"decisions", wall.size()},
                        {"proposal_decisions", proposals},
                        {"wall", obj(w)},
                        {"thread_cpu", obj(c)}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-12s %-10s %9s %10s %9s %9s %9s %9s\n", "setting", "clock", "episodes",
                "decisions", "p50(us)", "p99(us)", "max(us)", "mean(us)");
    for (const auto& [name, l] : {std::pair{"wall", w}, std::pair{"thread-cpu", c}})
      std::printf("%-12s %-10s %9lld %10zu %9.1f %9.1f %9.1f %9.1f\n", i.setting_name.c_str(), name,
                  static_cast<long long>(o.episodes), wall.size(), l.p50, l.p99, l.max, l.mean);
    std::printf(
        "(one thread; a decision = candidate generation + network%s; %lld chose a "
        "proposal; thread-cpu leaves out time preempted by other processes)\n",
        i.proposals ? " + proposals" : "", static_cast<long long>(proposals));
  }
  return 0;
}

}  // namespace

void AddExportCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand("export",
                                 "Write a robot bundle from a checkpoint "
                                 "(docs/deploy_runtime.md)");
  auto opt = std::make_shared<ExportOptions>();
  cmd->add_option("checkpoint", opt->checkpoint, "Checkpoint FILE.h5")->required();
  cmd->add_option("--out", opt->out, "Bundle file to write (atomically)")->required();
  cmd->add_option("--setting", opt->setting,
                  "Named setting the robot runs (default: the checkpoint's training setting)");
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->add_option("--golden-episodes", opt->golden_episodes,
                  "Golden episodes (eval's decisions) the runtime replays when it opens the "
                  "bundle")
      ->default_val(4);
  cmd->add_option("--golden-seed", opt->golden_seed,
                  "Seed of the golden episodes (eval's --seed: its sequences 0..N-1)")
      ->default_val(1);
  cmd->callback([opt, &run] { run = [opt] { return RunExport(*opt); }; });

  auto* bundle = app.add_subcommand("bundle", "Check or benchmark a robot bundle");
  bundle->require_subcommand(1);
  auto bopt = std::make_shared<BundleOptions>();
  auto* check =
      bundle->add_subcommand("check", "Open and verify a bundle: one line, OK or why not");
  check->add_option("bundle", bopt->bundle, "Bundle file")->required();
  check->callback([bopt, &run] { run = [bopt] { return RunCheck(*bopt); }; });
  auto* bench = bundle->add_subcommand(
      "bench", "Decision latency (candidates + network + proposals) on one thread: p50, p99");
  bench->add_option("bundle", bopt->bundle, "Bundle file")->required();
  bench->add_option("--episodes", bopt->episodes, "Generated episodes of the bundle's setting")
      ->default_val(200);
  bench->add_option("--seed", bopt->seed, "Seed of the sequences and episodes (as eval's)")
      ->default_val(1);
  bench->add_flag("--json", bopt->json, "Print one JSON object instead of the table");
  bench->add_option("--dump", bopt->dump,
                    "Also write the placements CSV (seq,idx,x,y,z,l,w,h), as `packtree eval "
                    "--count N --seed S --dump` writes it for the same checkpoint");
  bench->callback([bopt, &run] { run = [bopt] { return RunBench(*bopt); }; });
}

}  // namespace packtree::cli
