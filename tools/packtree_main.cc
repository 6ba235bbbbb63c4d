// packtree: online 3D bin packing with packing configuration trees, SW-GAN and diffusion.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "core/setting.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {

void AddSettingsCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand("settings", "List the named settings");
  cmd->callback([&run] {
    run = [] {
      for (const auto& name : NamedSettingNames()) {
        StatusOr<Setting> s = NamedSetting(name);
        std::printf("%s\n", s->Describe().c_str());
      }
      return 0;
    };
  });
}

}  // namespace packtree::cli

int main(int argc, char** argv) {
  CLI::App app{"packtree: online 3D bin packing (PCT + SW-GAN + diffusion), CPU-only"};
  app.require_subcommand(1);
  std::function<int()> run;
  packtree::cli::AddEvalCommand(app, run);
  packtree::cli::AddDatasetCommand(app, run);
  packtree::cli::AddSettingsCommand(app, run);
  packtree::cli::AddTrainCommand(app, run);
  packtree::cli::AddPlotCommand(app, run);
  packtree::cli::AddBenchCommand(app, run);
  packtree::cli::AddReplayCommand(app, run);
  packtree::cli::AddRenderCommand(app, run);
  packtree::cli::AddPhysicsCommand(app, run);
  packtree::cli::AddMeasureAccuracyCommand(app, run);
#ifdef PACKTREE_HAVE_DEPLOY_ROBOT
  packtree::cli::AddRobotCommands(app, run);
#endif
  packtree::cli::AddHandEyeCommands(app, run);
#ifdef PACKTREE_HAVE_DEPLOY_RUNTIME
  packtree::cli::AddExportCommand(app, run);
#endif
#ifdef PACKTREE_HAVE_DEPLOY_CELL
  packtree::cli::AddCellCommand(app, run);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return run ? run() : 0;
}
