// `packtree export` (a checkpoint -> a robot bundle) and `packtree bundle check|bench`
// (docs/deploy_runtime.md). Built when deploy/runtime is (PACKTREE_HAVE_DEPLOY_RUNTIME).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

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
  std::string bundle;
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

// The q-quantile (0 < q <= 1) of sorted values: the smallest value with at least q of them at or
// below it.
double Quantile(const std::vector<double>& sorted, double q) {
  const size_t rank = static_cast<size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::max<size_t>(rank, 1) - 1];
}

int RunBench(const BundleOptions& o) {
  if (o.episodes <= 0) return Fail(InvalidArgument("--episodes must be positive"));
  StatusOr<std::unique_ptr<deploy::Runtime>> rt_or = deploy::Runtime::Open(o.bundle);
  if (!rt_or.ok()) return Fail(rt_or.status());
  deploy::Runtime& rt = **rt_or;
  using Clock = std::chrono::steady_clock;
  std::vector<double> micros;  // (decisions) one Decide each: candidates, network, proposals
  int64_t proposals = 0;
  for (int64_t k = 0; k < o.episodes; ++k) {
    StatusOr<ItemSequence> items = GenerateSequence(rt.setting(), o.seed, k);
    if (!items.ok()) return Fail(items.status());
    rt.Reset(TestEpisodeSeed(o.seed, k));
    for (const Item& item : *items) {
      const auto t0 = Clock::now();
      StatusOr<std::optional<deploy::Placement>> d = rt.Decide(item);
      const auto t1 = Clock::now();
      if (!d.ok()) return Fail(d.status());
      micros.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      if (!d->has_value()) break;
      proposals += (*d)->from_proposal;
      Status st = rt.Observe(**d);
      if (!st.ok()) return Fail(st);
    }
  }
  std::sort(micros.begin(), micros.end());
  double mean = 0;
  for (double v : micros) mean += v;
  mean /= static_cast<double>(micros.size());
  const double p50 = Quantile(micros, 0.5), p99 = Quantile(micros, 0.99), max = micros.back();
  const deploy::BundleInfo& i = rt.info();
  if (o.json) {
    nlohmann::json j = {{"bundle", o.bundle},
                        {"setting", i.setting_name},
                        {"proposals", i.proposals},
                        {"episodes", o.episodes},
                        {"seed", o.seed},
                        {"decisions", micros.size()},
                        {"proposal_decisions", proposals},
                        {"p50_us", p50},
                        {"p99_us", p99},
                        {"max_us", max},
                        {"mean_us", mean}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-12s %9s %10s %9s %9s %9s %9s\n", "setting", "episodes", "decisions", "p50(us)",
                "p99(us)", "max(us)", "mean(us)");
    std::printf("%-12s %9lld %10zu %9.1f %9.1f %9.1f %9.1f\n", i.setting_name.c_str(),
                static_cast<long long>(o.episodes), micros.size(), p50, p99, max, mean);
    std::printf(
        "(one thread; a decision = candidate generation + network%s; %lld chose a "
        "proposal)\n",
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
  bench->callback([bopt, &run] { run = [bopt] { return RunBench(*bopt); }; });
}

}  // namespace packtree::cli
