// `packtree eval` and `packtree dataset`.
#include <cstdio>
#include <memory>

#include "core/formats.h"
#include "core/item_source.h"
#include "rollout/evaluation.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {

void AddEvalCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand("eval", "Evaluate a policy on sequences of a setting");
  auto opt = std::make_shared<EvalOptions>();
  cmd->add_option("--setting", opt->setting, "Named setting (see `packtree settings`)")->required();
  cmd->add_option("--policy", opt->policy, "heuristic:NAME or a checkpoint FILE.h5")
      ->default_val("heuristic:first-fit");
  cmd->add_option("--sequences", opt->sequences, "Sequence CSV (seq,idx,l,w,h[,density])");
  cmd->add_option("--density", opt->density,
                  "Densities of a --sequences file that has a density column: file (the "
                  "column's) or setting (the setting's constant items.density)")
      ->check(CLI::IsMember({"file", "setting"}))
      ->default_val("file");
  cmd->add_option("--first", opt->first, "First sequence of the file to use (0-based position)")
      ->default_val(0);
  cmd->add_option(
         "--count", opt->count,
         "Number of sequences (generated, or taken from the file; default: all of the file "
         "or 2000 generated)")
      ->default_val(-1);
  cmd->add_option("--seed", opt->seed, "Seed of generated sequences and of the episodes")
      ->default_val(1);
  cmd->add_option("--threads", opt->threads, "Worker threads (0: all cores)")->default_val(0);
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->add_option("--dump", opt->dump, "Write the placements CSV (seq,idx,x,y,z,l,w,h)");
  cmd->add_flag("--json", opt->json, "Print one JSON object instead of the table");
  cmd->add_flag("--end-on-fallback", opt->end_on_fallback,
                "End an episode when the heuristic's own rule finds no placement, as the PCT "
                "repository's heuristic code does (a diagnostic; by default the heuristic falls "
                "back to the environment's first-fit candidate and the episode ends only when "
                "the environment has no candidate)");
  cmd->callback([opt, &run] { run = [opt] { return RunEval(*opt); }; });
}

int RunEval(const EvalOptions& o) {
  // The protocol is rollout::Evaluate (shared with the Python module); this prints its outcome.
  rollout::EvalHooks hooks;
  hooks.note = [](const std::string& note) {
    std::fprintf(stderr, "packtree: note: %s\n", note.c_str());
  };
  std::unique_ptr<Progress> progress;
  hooks.progress = [&](int64_t done, int64_t total) {
    if (!progress) progress = std::make_unique<Progress>("eval " + o.setting, total);
    progress->Update(done);
  };
  StatusOr<rollout::EvalRun> run_or = rollout::Evaluate(o, hooks);
  if (progress) progress->Finish();
  if (!run_or.ok()) return Fail(run_or.status());
  const rollout::EvalRun& run = *run_or;
  const EvalSummary& s = run.summary;
  if (o.json) {
    std::printf("%s\n", rollout::EvalJson(o, run).dump().c_str());
  } else {
    std::printf("%-12s %-22s %8s %8s %11s %7s %9s\n", "setting", "policy", "episodes", "Uti(%)",
                "Var(x1e-3)", "Num", "ms/item");
    std::printf("%-12s %-22s %8lld %8.2f %11.2f %7.2f %9.4f\n", run.setting.name.c_str(),
                o.policy.c_str(), static_cast<long long>(s.episodes), 100.0 * s.mean_utilization,
                1e3 * s.variance_utilization, s.mean_packed, 1e3 * s.seconds_per_item);
    std::printf("(%s; %d threads, %.2f s wall%s%s%s)\n", run.setting.Describe().c_str(),
                run.threads, run.wall_seconds,
                o.end_on_fallback ? "; episodes end at the policy's first fallback" : "",
                o.dump.empty() ? "" : "; placements written to ", o.dump.c_str());
  }
  return 0;
}

void AddDatasetCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand("dataset", "Write generated sequences of a setting to a CSV file");
  auto opt = std::make_shared<DatasetOptions>();
  cmd->add_option("--setting", opt->setting, "Named setting")->required();
  cmd->add_option("--count", opt->count, "Number of sequences")->default_val(2000);
  cmd->add_option("--seed", opt->seed, "Seed")->default_val(1);
  cmd->add_option("--out", opt->out, "Output CSV")->required();
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->callback([opt, &run] { run = [opt] { return RunDataset(*opt); }; });
}

int RunDataset(const DatasetOptions& o) {
  StatusOr<Setting> s = ResolveSetting(o.setting, o.overrides);
  if (!s.ok()) return Fail(s.status());
  if (o.count <= 0) return Fail(InvalidArgument("--count must be positive"));
  SequenceFile f;
  for (int64_t k = 0; k < o.count; ++k) {
    StatusOr<ItemSequence> seq = GenerateSequence(*s, o.seed, k);
    if (!seq.ok()) return Fail(seq.status());
    f.ids.push_back(k);
    f.sequences.push_back(std::move(seq).value());
  }
  Status st = WriteSequenceCsv(o.out, f);
  if (!st.ok()) return Fail(st);
  std::fprintf(stderr, "wrote %lld sequences of %s to %s\n", static_cast<long long>(o.count),
               s->name.c_str(), o.out.c_str());
  return 0;
}

}  // namespace packtree::cli
