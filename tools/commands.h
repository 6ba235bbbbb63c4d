// The subcommands of the `packtree` command line.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace packtree::cli {

struct EvalOptions {
  std::string setting, policy, sequences, dump;
  std::string density = "file";  // a sequence file's densities: "file" or "setting"
  std::vector<std::string> overrides;
  int64_t first = 0, count = -1;
  uint64_t seed = 1;
  int threads = 0;
  bool json = false;
  bool end_on_fallback = false;
};
void AddEvalCommand(CLI::App& app, std::function<int()>& run);
int RunEval(const EvalOptions& options);

struct DatasetOptions {
  std::string setting, out;
  std::vector<std::string> overrides;
  int64_t count = 2000;
  uint64_t seed = 1;
};
void AddDatasetCommand(CLI::App& app, std::function<int()>& run);
int RunDataset(const DatasetOptions& options);

void AddSettingsCommand(CLI::App& app, std::function<int()>& run);
void AddBenchCommand(CLI::App& app, std::function<int()>& run);
void AddReplayCommand(CLI::App&, std::function<int()>&);
void AddTrainCommand(CLI::App& app, std::function<int()>& run);
void AddPlotCommand(CLI::App& app, std::function<int()>& run);
void AddRenderCommand(CLI::App& app, std::function<int()>& run);
// `packtree physics` (tools/physics_command.cc; fails with a message without physics/).
void AddPhysicsCommand(CLI::App& app, std::function<int()>& run);
// `packtree export` and `packtree bundle check|bench` (tools/export_command.cc; built with
// deploy/runtime, PACKTREE_HAVE_DEPLOY_RUNTIME).
void AddExportCommand(CLI::App& app, std::function<int()>& run);

}  // namespace packtree::cli
