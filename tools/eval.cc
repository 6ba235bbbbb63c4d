// `packtree eval` and `packtree dataset`.
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>

#include "core/evaluate.h"
#include "core/formats.h"
#include "core/item_source.h"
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

// Which densities the items of a sequence file carry (the file's column or the setting's
// constant), as --density chose; returns the note to print ("" when there is no choice to tell).
static StatusOr<std::string> ApplyDensityChoice(const EvalOptions& o, const Setting& setting,
                                                bool file_has_density, SequenceFile* seqs) {
  const bool constant = setting.items.density_kind == DensityKind::kConstant;
  char value[32];
  std::snprintf(value, sizeof value, "%g", setting.items.density);
  if (o.density == "setting") {
    if (!constant)
      return InvalidArgument("--density setting: " + setting.name +
                             " draws densities at random (items.density_kind=uniform01); a "
                             "sequence file needs its own density column");
    for (auto& seq : seqs->sequences)
      for (auto& item : seq) item.density = setting.items.density;
    return file_has_density ? o.sequences + " has a density column: using " + setting.name +
                                  "'s constant density " + value + " instead (--density setting)"
                            : std::string();
  }
  if (file_has_density && constant)
    return o.sequences + " has a density column: using the file's densities, not " + setting.name +
           "'s constant " + value + " (--density setting uses the setting's)";
  if (!file_has_density && !constant)
    return o.sequences + " has no density column: every item has density 1 (" + setting.name +
           " draws densities U(0,1] for generated sequences)";
  return std::string();
}

int RunEval(const EvalOptions& o) {
  StatusOr<Setting> setting_or = ResolveSetting(o.setting, o.overrides);
  if (!setting_or.ok()) return Fail(setting_or.status());
  const Setting setting = *setting_or;
  std::vector<std::string> notes;
  StatusOr<std::unique_ptr<Policy>> policy_or = MakePolicy(o.policy, setting, &notes);
  if (!policy_or.ok()) return Fail(policy_or.status());
  for (const std::string& note : notes) std::fprintf(stderr, "packtree: note: %s\n", note.c_str());
  std::unique_ptr<Policy> prototype = std::move(policy_or).value();

  SequenceFile seqs;
  if (!o.sequences.empty()) {
    StatusOr<SequenceFile> f = ReadSequenceCsv(o.sequences);
    if (!f.ok()) return Fail(f.status());
    const int64_t total = static_cast<int64_t>(f->sequences.size());
    if (o.first < 0 || o.first >= total)
      return Fail(InvalidArgument("--first " + std::to_string(o.first) + " is outside the " +
                                  std::to_string(total) + " sequences of " + o.sequences));
    const int64_t n = o.count < 0 ? total - o.first : std::min<int64_t>(o.count, total - o.first);
    seqs.ids.assign(f->ids.begin() + o.first, f->ids.begin() + o.first + n);
    seqs.sequences.assign(f->sequences.begin() + o.first, f->sequences.begin() + o.first + n);
    StatusOr<std::string> note = ApplyDensityChoice(o, setting, f->has_density, &seqs);
    if (!note.ok()) return Fail(note.status());
    if (!note->empty()) std::fprintf(stderr, "packtree: note: %s\n", note->c_str());
  } else {
    const int64_t n = o.count < 0 ? 2000 : o.count;
    if (n <= 0) return Fail(InvalidArgument("--count must be positive"));
    for (int64_t k = 0; k < n; ++k) {
      StatusOr<ItemSequence> s = GenerateSequence(setting, o.seed, k);
      if (!s.ok()) return Fail(s.status());
      seqs.ids.push_back(k);
      seqs.sequences.push_back(std::move(s).value());
    }
  }
  for (size_t k = 0; k < seqs.sequences.size(); ++k) {
    Status st = ValidateSequenceForSetting(setting, seqs.sequences[k], seqs.ids[k]);
    if (!st.ok())
      return Fail(
          Status(st.code(), (o.sequences.empty() ? "" : o.sequences + ": ") + st.message()));
  }

  const int threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  // The episodes run in an arena of `threads` workers (no process-wide global_control).
  tbb::task_arena arena(threads);
  struct Worker {
    Environment env;
    std::unique_ptr<Policy> policy;
  };
  tbb::enumerable_thread_specific<std::unique_ptr<Worker>> workers;
  const int64_t n = static_cast<int64_t>(seqs.sequences.size());
  std::vector<EpisodeResult> results(n);
  std::vector<Status> errors(n);
  std::atomic<int64_t> finished{0};
  Progress progress("eval " + setting.name, n);
  std::mutex progress_mu;
  const auto t0 = std::chrono::steady_clock::now();
  arena.execute([&] {
    tbb::parallel_for(int64_t{0}, n, [&](int64_t k) {
      auto& w = workers.local();
      if (!w) w.reset(new Worker{Environment(setting), prototype->Clone()});
      StatusOr<EpisodeResult> r =
          RunEpisode(w->env, *w->policy, seqs.sequences[k], TestEpisodeSeed(o.seed, k),
                     !o.dump.empty(), o.end_on_fallback);
      if (r.ok())
        results[k] = std::move(r).value();
      else
        errors[k] = r.status();
      const int64_t done = ++finished;
      if (progress_mu.try_lock()) {
        progress.Update(done);
        progress_mu.unlock();
      }
    });
  });
  progress.Finish();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int64_t k = 0; k < n; ++k)
    if (!errors[k].ok())
      return Fail(Status(errors[k].code(),
                         "sequence " + std::to_string(seqs.ids[k]) + ": " + errors[k].message()));

  if (!o.dump.empty()) {
    PlacementFile pf;
    pf.ids = seqs.ids;
    for (auto& r : results) pf.placements.push_back(r.placements);
    Status st = WritePlacementsCsv(o.dump, pf);
    if (!st.ok()) return Fail(st);
  }
  const EvalSummary s = Summarize(results);
  if (o.json) {
    nlohmann::json j = {{"setting", setting.name},
                        {"policy", o.policy},
                        {"scheme", ToString(setting.scheme)},
                        {"stability", ToString(setting.stability)},
                        {"sequences", o.sequences.empty() ? "generated" : o.sequences},
                        {"episodes", s.episodes},
                        {"utilization", s.mean_utilization},
                        {"variance_x1e3", s.variance_utilization * 1e3},
                        {"num", s.mean_packed},
                        {"ms_per_item", s.seconds_per_item * 1e3},
                        {"end_on_fallback", o.end_on_fallback},
                        {"threads", threads},
                        {"wall_seconds", wall}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%-12s %-22s %8s %8s %11s %7s %9s\n", "setting", "policy", "episodes", "Uti(%)",
                "Var(x1e-3)", "Num", "ms/item");
    std::printf("%-12s %-22s %8lld %8.2f %11.2f %7.2f %9.4f\n", setting.name.c_str(),
                o.policy.c_str(), static_cast<long long>(s.episodes), 100.0 * s.mean_utilization,
                1e3 * s.variance_utilization, s.mean_packed, 1e3 * s.seconds_per_item);
    std::printf("(%s; %d threads, %.2f s wall%s%s%s)\n", setting.Describe().c_str(), threads, wall,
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
