// Shared pieces of the packtree subcommands.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"
#include "core/setting.h"
#include "core/status.h"
#include "rollout/evaluation.h"

namespace packtree::cli {

// Prints "packtree: <message>" to stderr and returns exit code 1.
int Fail(const Status& status);

// Creates the folder `path` (and its parents) unless it exists; the error names `option`.
Status MakeFolder(const std::string& path, const std::string& option);

// The named setting with every --set key=value override applied: packtree::ResolveSetting
// (core/setting.h), found from this namespace unqualified.

// "heuristic:NAME" or a checkpoint FILE.h5 (rollout/evaluation.h, shared with the Python module).
using rollout::MakePolicy;

// A progress bar with ETA on stderr, drawn only when stderr is a terminal.
class Progress {
 public:
  Progress(std::string label, int64_t total);
  void Update(int64_t done);
  void Finish();
  bool is_tty() const { return tty_; }
  void SetSuffix(std::string suffix) { suffix_ = std::move(suffix); }

 private:
  std::string label_, suffix_;
  int64_t total_;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace packtree::cli
