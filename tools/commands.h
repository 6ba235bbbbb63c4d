// The subcommands of the `packtree` command line.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rollout/evaluation.h"

namespace packtree::cli {

// The evaluation's options (rollout::EvalRequest, shared with the Python module) and the output's.
struct EvalOptions : rollout::EvalRequest {
  bool json = false;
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
// `packtree bench allreduce` (tools/bench_allreduce.cc), under AddBenchCommand's `bench`.
void AddBenchAllReduceCommand(CLI::App& bench, std::function<int()>& run);
void AddReplayCommand(CLI::App&, std::function<int()>&);
void AddTrainCommand(CLI::App& app, std::function<int()>& run);
void AddPlotCommand(CLI::App& app, std::function<int()>& run);
void AddRenderCommand(CLI::App& app, std::function<int()>& run);
// `packtree physics` (tools/physics_command.cc; fails with a message without physics/).
void AddPhysicsCommand(CLI::App& app, std::function<int()>& run);
// `packtree measure-accuracy` (tools/vision_command.cc; fails with a message without
// deploy/vision).
void AddMeasureAccuracyCommand(CLI::App&, std::function<int()>&);
// `packtree calibrate hand-eye` and `hand-eye-demo` (under the robot's `calibrate` if it exists).
void AddHandEyeCommands(CLI::App&, std::function<int()>&);
// `packtree fake-robot` and `packtree calibrate` (tools/robot_command.cc; built with
// deploy/robot, PACKTREE_HAVE_DEPLOY_ROBOT).
void AddRobotCommands(CLI::App& app, std::function<int()>& run);
// `packtree export` and `packtree bundle check|bench` (tools/export_command.cc; built with
// deploy/runtime, PACKTREE_HAVE_DEPLOY_RUNTIME).
void AddExportCommand(CLI::App& app, std::function<int()>& run);
// `packtree cell` (tools/cell_command.cc; built with deploy/cell, PACKTREE_HAVE_DEPLOY_CELL).
void AddCellCommand(CLI::App& app, std::function<int()>& run);

}  // namespace packtree::cli
