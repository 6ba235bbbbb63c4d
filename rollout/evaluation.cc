#include "rollout/evaluation.h"

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>

#include "core/heuristics.h"
#include "core/item_source.h"
#include "model/network_policy.h"

namespace packtree::rollout {

StatusOr<std::unique_ptr<Policy>> MakePolicy(const std::string& spec, const Setting& setting,
                                             std::vector<std::string>* notes) {
  const std::string prefix = "heuristic:";
  if (spec.rfind(prefix, 0) == 0) return MakeHeuristic(spec.substr(prefix.size()), setting);
  if (spec.size() > 3 && spec.substr(spec.size() - 3) == ".h5")
    return model::LoadNetworkPolicy(spec, setting, notes);
  return InvalidArgument("policy '" + spec + "' must be heuristic:NAME or a checkpoint FILE.h5");
}

namespace {

// Which densities the items of a sequence file carry (the file's column or the setting's
// constant), as --density chose; returns the note to print ("" when there is no choice to tell).
StatusOr<std::string> ApplyDensityChoice(const EvalRequest& o, const Setting& setting,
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

StatusOr<SequenceFile> EvalSequences(const EvalRequest& o, const Setting& setting,
                                     const EvalHooks& hooks) {
  SequenceFile seqs;
  if (!o.sequences.empty()) {
    PACKTREE_ASSIGN_OR_RETURN(SequenceFile f, ReadSequenceCsv(o.sequences));
    const int64_t total = static_cast<int64_t>(f.sequences.size());
    if (o.first < 0 || o.first >= total)
      return InvalidArgument("--first " + std::to_string(o.first) + " is outside the " +
                             std::to_string(total) + " sequences of " + o.sequences);
    const int64_t n = o.count < 0 ? total - o.first : std::min<int64_t>(o.count, total - o.first);
    seqs.ids.assign(f.ids.begin() + o.first, f.ids.begin() + o.first + n);
    seqs.sequences.assign(f.sequences.begin() + o.first, f.sequences.begin() + o.first + n);
    PACKTREE_ASSIGN_OR_RETURN(std::string note,
                              ApplyDensityChoice(o, setting, f.has_density, &seqs));
    if (!note.empty() && hooks.note) hooks.note(note);
  } else {
    const int64_t n = o.count < 0 ? 2000 : o.count;
    if (n <= 0) return InvalidArgument("--count must be positive");
    for (int64_t k = 0; k < n; ++k) {
      PACKTREE_ASSIGN_OR_RETURN(ItemSequence s, GenerateSequence(setting, o.seed, k));
      seqs.ids.push_back(k);
      seqs.sequences.push_back(std::move(s));
    }
  }
  for (size_t k = 0; k < seqs.sequences.size(); ++k) {
    Status st = ValidateSequenceForSetting(setting, seqs.sequences[k], seqs.ids[k]);
    if (!st.ok())
      return Status(st.code(), (o.sequences.empty() ? "" : o.sequences + ": ") + st.message());
  }
  return seqs;
}

}  // namespace

StatusOr<EvalRun> Evaluate(const EvalRequest& o, const EvalHooks& hooks) {
  if (o.density != "file" && o.density != "setting")
    return InvalidArgument("--density must be file or setting, not '" + o.density + "'");
  EvalRun run;
  PACKTREE_ASSIGN_OR_RETURN(run.setting, ResolveSetting(o.setting, o.overrides));
  const Setting& setting = run.setting;
  std::vector<std::string> notes;
  PACKTREE_ASSIGN_OR_RETURN(std::unique_ptr<Policy> prototype,
                            MakePolicy(o.policy, setting, &notes));
  if (hooks.note)
    for (const std::string& note : notes) hooks.note(note);
  PACKTREE_ASSIGN_OR_RETURN(SequenceFile seqs, EvalSequences(o, setting, hooks));

  run.threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  // The episodes run in an arena of `threads` workers (no process-wide global_control).
  tbb::task_arena arena(run.threads);
  struct Worker {
    Environment env;
    std::unique_ptr<Policy> policy;
  };
  tbb::enumerable_thread_specific<std::unique_ptr<Worker>> workers;
  const int64_t n = static_cast<int64_t>(seqs.sequences.size());
  run.results.resize(n);
  std::vector<Status> errors(n);
  std::atomic<int64_t> finished{0};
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
        run.results[k] = std::move(r).value();
      else
        errors[k] = r.status();
      const int64_t done = ++finished;
      if (hooks.progress && progress_mu.try_lock()) {
        hooks.progress(done, n);
        progress_mu.unlock();
      }
    });
  });
  run.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int64_t k = 0; k < n; ++k)
    if (!errors[k].ok())
      return Status(errors[k].code(),
                    "sequence " + std::to_string(seqs.ids[k]) + ": " + errors[k].message());

  if (!o.dump.empty()) {
    PlacementFile pf;
    pf.ids = seqs.ids;
    for (auto& r : run.results) pf.placements.push_back(r.placements);
    PACKTREE_RETURN_IF_ERROR(WritePlacementsCsv(o.dump, pf));
  }
  run.ids = std::move(seqs.ids);
  run.summary = Summarize(run.results);
  return run;
}

nlohmann::json EvalJson(const EvalRequest& o, const EvalRun& run) {
  const EvalSummary& s = run.summary;
  return {{"setting", run.setting.name},
          {"policy", o.policy},
          {"scheme", ToString(run.setting.scheme)},
          {"stability", ToString(run.setting.stability)},
          {"sequences", o.sequences.empty() ? "generated" : o.sequences},
          {"episodes", s.episodes},
          {"utilization", s.mean_utilization},
          {"variance_x1e3", s.variance_utilization * 1e3},
          {"num", s.mean_packed},
          {"ms_per_item", s.seconds_per_item * 1e3},
          {"end_on_fallback", o.end_on_fallback},
          {"threads", run.threads},
          {"wall_seconds", run.wall_seconds}};
}

}  // namespace packtree::rollout
