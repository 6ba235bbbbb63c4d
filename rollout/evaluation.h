// The evaluation protocol of `packtree eval` as a library call, so the CLI and the Python module
// (python/, `packtree.evaluate`) run the same code and report the same JSON: a policy (a heuristic
// or a checkpoint) over generated or file sequences, one online episode per sequence in parallel
// on oneTBB (core RunEpisode, episode k seeded TestEpisodeSeed(seed, k)), summarised by Summarize.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/evaluate.h"
#include "core/formats.h"
#include "core/policy.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree::rollout {

// "heuristic:NAME" or a checkpoint FILE.h5; `notes` (optional) receives the checkpoint's
// differences from `setting` (model::LoadNetworkPolicy).
StatusOr<std::unique_ptr<Policy>> MakePolicy(const std::string& spec, const Setting& setting,
                                             std::vector<std::string>* notes = nullptr);

// What to evaluate: the options of `packtree eval` (tools/eval.cc documents each).
struct EvalRequest {
  std::string setting;                 // a named preset
  std::vector<std::string> overrides;  // key=value, applied in order
  std::string policy = "heuristic:first-fit";
  std::string sequences;          // a sequence CSV; empty: generated sequences
  std::string density = "file";   // a sequence file's densities: "file" or "setting"
  int64_t first = 0, count = -1;  // count -1: all of the file, or 2000 generated
  uint64_t seed = 1;
  int threads = 0;   // 0: all cores
  std::string dump;  // a placements CSV to write ("" : none)
  bool end_on_fallback = false;
};

struct EvalRun {
  Setting setting;
  std::vector<int64_t> ids;            // (n) the sequence id of each episode
  std::vector<EpisodeResult> results;  // (n)
  EvalSummary summary;
  int threads = 0;
  double wall_seconds = 0.0;
};

struct EvalHooks {
  std::function<void(const std::string&)> note;               // a note for the user (stderr)
  std::function<void(int64_t done, int64_t total)> progress;  // from worker threads, serialised
};

// Runs the evaluation; writes request.dump when given. Errors name the option, file or sequence.
StatusOr<EvalRun> Evaluate(const EvalRequest& request, const EvalHooks& hooks = {});

// The object `packtree eval --json` prints.
nlohmann::json EvalJson(const EvalRequest& request, const EvalRun& run);

}  // namespace packtree::rollout
