// `packtree train`: the main job. Trains a policy on a setting, keeps the best validation
// checkpoint, writes a CSV log and a PNG curve, and ends with the test results table.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>

#include "core/evaluate.h"
#include "core/item_source.h"
#include "kernels/kernel_path.h"
#include "tools/cli_common.h"
#include "tools/commands.h"
#include "train/config.h"
#include "train/distributed.h"
#include "train/plot.h"
#include "train/trainer.h"

namespace packtree::cli {

namespace {

std::atomic<bool> g_stop{false};
// First Ctrl-C: finish the update, save checkpoint_last.h5, skip the test evaluation, exit 130.
// A second one ends the process at once (the default action); checkpoints are written to a
// temporary file and renamed, so the previous checkpoint_last.h5 stays intact.
void OnSigint(int) {
  g_stop.store(true);
  static const char kMessage[] =
      "\npacktree: stopping after this update and saving a checkpoint (Ctrl-C again to quit "
      "without saving)\n";
  [[maybe_unused]] ssize_t n = write(STDERR_FILENO, kMessage, sizeof(kMessage) - 1);
  std::signal(SIGINT, SIG_DFL);
}

// SIGUSR1 (mpirun forwards it to every rank; Slurm: #SBATCH --signal=USR1@120): the same stop as
// the first Ctrl-C, decided over the ranks, without the message.
void OnStopSignal(int) { g_stop.store(true); }

struct TrainCliOptions {
  std::string setting, config_file, out = "runs/train", resume, init;
  std::vector<std::string> sets;
  int64_t steps = -1;
  double minutes = -1;
  int64_t test_count = 2000;
  uint64_t test_seed = 1;
};

int RunTrain(const TrainCliOptions& o) {
  train::TrainConfig config;
  if (!o.config_file.empty()) {
    StatusOr<train::TrainConfig> c = train::TrainConfig::FromFile(o.config_file);
    if (!c.ok()) return Fail(c.status());
    config = *c;
  }
  if (!o.setting.empty()) config.setting = o.setting;
  if (o.steps >= 0) config.steps = o.steps;
  if (o.minutes >= 0) config.minutes = o.minutes;
  if (!o.init.empty()) config.init_policy = o.init;
  for (const auto& kv : o.sets)
    if (Status st = config.Apply(kv); !st.ok()) return Fail(st);
  if (Status st = config.Validate(); !st.ok()) return Fail(st);
  StatusOr<Setting> setting = config.ResolveSetting();
  if (!setting.ok()) return Fail(setting.status());

  // Under mpirun / srun: the job's ranks (docs/cluster.md); rank 0 alone prints and writes the
  // log, checkpoints and results. A launcher asking for several ranks on a build without MPI
  // fails here, naming the build option.
  StatusOr<std::unique_ptr<train::Communicator>> comm =
      train::MakeCommunicator(config.mpi_timeout_s);
  if (!comm.ok()) return Fail(comm.status());
  const int rank = (*comm)->rank(), ranks = (*comm)->size();
  // The kernels' instruction set (kernels/kernel_path.h): every rank of a job must run the same
  // one for identical parameters (the checksum stops a job whose ranks drift apart).
  if (rank == 0)
    std::fprintf(
        stderr, "train %s: %d rank(s) x %s thread(s), kernels %s%s\n", config.setting.c_str(),
        ranks, config.threads > 0 ? std::to_string(config.threads).c_str() : "all",
        kernels::IsaName(),
        ranks > 1
            ? (std::string(", reduction ") + train::ReductionName((*comm)->EffectiveReduction()))
                  .c_str()
            : "");
  std::signal(SIGINT, OnSigint);
  std::signal(SIGUSR1, OnStopSignal);
  // Ranks other than 0 draw no bar: quiet and not a terminal.
  Progress bar("train " + config.setting,
               config.steps > 0 ? config.steps : static_cast<int64_t>(config.minutes * 60));
  train::TrainOptions options;
  options.comm = comm->get();
  options.out_dir = o.out;
  options.resume = o.resume;
  options.stop = &g_stop;
  const bool by_time = config.steps <= 0;
  // "74.5%", or "-" before the first validation.
  auto percent = [](double v) {
    if (v < 0) return std::string("-");
    char text[16];
    std::snprintf(text, sizeof text, "%.1f%%", 100 * v);
    return std::string(text);
  };
  const bool proposer = config.diffusion_samples > 0;
  options.on_progress = [&](const train::TrainProgress& p) {
    if (rank != 0) return;
    bar.Update(by_time ? static_cast<int64_t>(p.wall_seconds) : p.env_steps);
    // The proposer's share of feasible samples, of new leaves among them, of decisions taken.
    const std::string proposals =
        proposer ? "  proposals feasible " + percent(p.proposal_feasible) + " novel " +
                       percent(p.proposal_novel) +
                       (p.proposals_joined ? " picked " + percent(p.proposal_picked)
                                           : std::string(" (not joined)"))
                 : std::string();
    if (!bar.is_tty() && p.updates % 10 == 0)
      std::fprintf(stderr,
                   "update %lld  steps %lld  %.0f steps/s  train %.1f%%  val %s (best %s)%s\n",
                   static_cast<long long>(p.updates), static_cast<long long>(p.env_steps),
                   p.steps_per_second, 100 * p.train_utilization, percent(p.validation).c_str(),
                   percent(p.best_validation).c_str(), proposals.c_str());
    bar.SetSuffix("val " + percent(p.validation) + " best " + percent(p.best_validation) + " " +
                  std::to_string(static_cast<int>(p.steps_per_second)) + " steps/s" + proposals);
  };
  StatusOr<train::TrainResult> result = train::Train(config, options);
  if (!result.ok() && ranks > 1) {
    // The other ranks may wait in a collective: end the whole job now.
    std::fprintf(stderr, "packtree: rank %d: %s\n", rank, result.status().ToString().c_str());
    (*comm)->Abort(1);
  }
  comm->reset();  // MPI_Finalize: every rank is done with the others
  if (rank != 0) return result.ok() ? (result->interrupted ? 130 : 0) : Fail(result.status());
  bar.Finish();
  if (!result.ok()) return Fail(result.status());
  if (ranks > 1)
    std::printf("%d ranks x %d threads: %.1f s in gradient reductions (rank 0), %.1f MB reduced\n",
                ranks, config.threads, result->last.reduce_seconds,
                result->last.reduce_bytes / 1e6);
  const train::TrainProgress& p = result->last;
  // "other": checkpoints, the log and the replay flush between the timed phases.
  const double other = p.wall_seconds - p.split_since_seconds - p.rollout_seconds -
                       p.update_seconds - p.validation_seconds;
  std::string since;
  if (p.split_since_seconds > 0)
    since = ", over the " + std::to_string(std::lround(p.wall_seconds - p.split_since_seconds)) +
            " s since the resume: the checkpoint predates the time split";
  std::printf(
      "%s after %lld updates, %lld environment steps, %.1f s (%.0f steps/s; rollout %.0f s, "
      "update %.0f s, validation %.0f s, other %.0f s%s)\n",
      result->interrupted ? "interrupted" : "finished", static_cast<long long>(p.updates),
      static_cast<long long>(p.env_steps), p.wall_seconds, p.steps_per_second, p.rollout_seconds,
      p.update_seconds, p.validation_seconds, std::max(0.0, other), since.c_str());
  if (p.best_validation >= 0)
    std::printf("best validation utilization %.2f%% (%d sequences, seed %llu)\n",
                100 * p.best_validation, config.val_sequences,
                static_cast<unsigned long long>(config.val_seed));
  else
    std::printf("no validation ran (val_every = %d updates); the best checkpoint is the last\n",
                config.val_every);
  // Each rank writes its own replay file (replay_rank<R>.h5, R = 0 .. ranks - 1).
  std::string replay = result->replay_file;
  if (ranks > 1 && !replay.empty()) {
    const size_t at = replay.rfind("replay_rank0.h5");
    if (at != std::string::npos)
      replay = replay.substr(0, at) + "replay_rank{0.." + std::to_string(ranks - 1) + "}.h5";
  }
  std::printf("wrote %s, %s, %s, %s%s%s\n", result->best_checkpoint.c_str(),
              result->last_checkpoint.c_str(), result->log_csv.c_str(), result->curve_png.c_str(),
              replay.empty() ? "" : ", ", replay.c_str());
  if (result->interrupted) {
    // Ctrl-C means "stop now": no test evaluation, and the shell sees the interrupt (128 + 2).
    std::string sets;
    for (const std::string& kv : config.setting_overrides) sets += " --set " + kv;
    std::printf(
        "interrupted: resume with --resume %s --out %s; the test table was skipped (packtree eval "
        "--setting %s%s --policy %s --count %lld --seed %llu)\n",
        result->last_checkpoint.c_str(), o.out.c_str(), config.setting.c_str(), sets.c_str(),
        result->best_checkpoint.c_str(), static_cast<long long>(o.test_count),
        static_cast<unsigned long long>(o.test_seed));
    return 130;
  }
  if (o.test_count <= 0) return 0;
  // The results table: the best checkpoint on the test sequences (generated with the test seed).
  EvalOptions eval;
  eval.setting = config.setting;
  eval.overrides = config.setting_overrides;
  eval.policy = result->best_checkpoint;
  eval.count = o.test_count;
  eval.seed = o.test_seed;
  std::printf("\nTest (%lld sequences, seed %llu, greedy):\n", static_cast<long long>(o.test_count),
              static_cast<unsigned long long>(o.test_seed));
  std::fflush(stdout);
  return RunEval(eval);
}

struct PlotCliOptions {
  std::vector<std::string> logs;  // FILE or FILE=LABEL
  std::string out, title = "training curves";
};

int RunPlot(const PlotCliOptions& o) {
  std::vector<std::string> labels;
  std::vector<std::vector<train::CurvePoint>> runs;
  for (const std::string& spec : o.logs) {
    const size_t eq = spec.find('=');
    const std::string path = spec.substr(0, eq);
    StatusOr<std::vector<train::CurvePoint>> points = train::ReadCurveCsv(path);
    if (!points.ok()) return Fail(points.status());
    if (points->empty()) return Fail(InvalidArgument(path + ": the training log has no rows"));
    labels.push_back(eq == std::string::npos ? path : spec.substr(eq + 1));
    runs.push_back(std::move(*points));
  }
  if (Status st = train::WriteCurvesPng(o.out, o.title, labels, runs); !st.ok()) return Fail(st);
  std::printf("wrote %s (%zu runs)\n", o.out.c_str(), runs.size());
  return 0;
}

}  // namespace

void AddPlotCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd =
      app.add_subcommand("plot", "Overlay the curves of training logs (train_log.csv) in one PNG");
  auto o = std::make_shared<PlotCliOptions>();
  cmd->add_option("--log", o->logs, "A run's train_log.csv, optionally FILE=LABEL (repeatable)")
      ->required();
  cmd->add_option("--out", o->out, "PNG to write")->required();
  cmd->add_option("--title", o->title, "Caption")->default_val("training curves");
  cmd->callback([o, &run] { run = [o] { return RunPlot(*o); }; });
}

void AddTrainCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand("train", "Train a policy (PPO + SW-GAN) on a setting");
  cmd->footer(
      "Data parallel on N ranks: mpirun -np N packtree train ... (or srun --mpi=pmix); num_envs "
      "and minibatch are global, threads per rank (docs/cluster.md).\n"
      "Environment: PACKTREE_ISA=baseline|avx2|avx512 (the kernels' instruction set; default: "
      "the best the CPU has), PACKTREE_REDUCTION=auto|halving|alltoall (the ranks' sum; the "
      "same bits either way).");
  auto o = std::make_shared<TrainCliOptions>();
  cmd->add_option("--setting", o->setting, "Named setting (default: the config's, pct-s1)");
  cmd->add_option("--config", o->config_file, "JSON config (docs/training.md)");
  cmd->add_option("--set", o->sets,
                  "Config override key=value (repeatable; setting.KEY=V for the setting)");
  cmd->add_option("--steps", o->steps, "Environment steps budget (0: none)");
  cmd->add_option("--minutes", o->minutes, "Wall-clock budget in minutes (0: none)");
  cmd->add_option("--out", o->out, "Output folder")->default_val("runs/train");
  cmd->add_option("--resume", o->resume, "Resume from a checkpoint written by packtree train");
  cmd->add_option("--init", o->init,
                  "Start from a policy's parameters (fine-tuning; config key init_policy): same "
                  "network shapes, fresh optimiser and counters");
  cmd->add_option("--test-count", o->test_count, "Test sequences evaluated at the end (0: skip)")
      ->default_val(2000);
  cmd->add_option("--test-seed", o->test_seed, "Seed of the test sequences")->default_val(1);
  // A later value overrides an earlier one, so that `tools/run.sh --minutes 30 --out runs/long`
  // overrides the script's own --minutes 10 --out runs/main.
  for (const char* name : {"--setting", "--config", "--steps", "--minutes", "--out", "--resume",
                           "--init", "--test-count", "--test-seed"})
    cmd->get_option(name)->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  cmd->callback([o, &run] { run = [o] { return RunTrain(*o); }; });
}

}  // namespace packtree::cli
