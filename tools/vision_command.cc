// `packtree measure-accuracy`: the box measurement's accuracy on random synthetic depth scenes
// (deploy/vision/accuracy.h, docs/deploy_vision.md); `packtree calibrate hand-eye` (the
// camera-to-tool transform from board captures) and `packtree calibrate hand-eye-demo`
// (synthetic board captures with a known answer).
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "core/formats.h"
#include "tools/cli_common.h"
#include "tools/commands.h"
#ifdef PACKTREE_HAVE_VISION
#include "deploy/vision/accuracy.h"
#include "deploy/vision/handeye.h"
#include "deploy/vision/synthetic.h"
#endif

namespace packtree::cli {

namespace {

struct MeasureAccuracyOptions {
  int64_t scenes = 200;
  uint64_t seed = 1;
  int width = 640, height = 480;
  double grid_mm = 20, tolerance_mm = 5;
  double sigma = 0.0025;  // deploy/vision/synthetic.h NoiseModel::sigma_per_m2's default
  int min_units = 1, max_units = 5;
  bool json = false, calibrate_bias = false, list = false;
  std::string out;
};

#ifdef PACKTREE_HAVE_VISION
int RunMeasureAccuracy(const MeasureAccuracyOptions& o) {
  using namespace packtree::deploy::vision;
  if (o.scenes < 1) return Fail(InvalidArgument("--scenes must be >= 1"));
  if (o.grid_mm <= 0) return Fail(InvalidArgument("--grid-mm must be > 0"));
  if (o.min_units < 1 || o.max_units < o.min_units)
    return Fail(InvalidArgument("--min-units must be >= 1 and <= --max-units"));
  const Intrinsics in = D435Intrinsics(o.width, o.height);
  Status valid = ValidateIntrinsics(in, "--width/--height");
  if (!valid.ok()) return Fail(valid);
  MeasureOptions measure;
  measure.grid_mm = o.grid_mm;
  measure.min_units = o.min_units;
  measure.max_units = o.max_units;
  measure.snap_tolerance_mm = o.tolerance_mm;
  if (o.calibrate_bias) measure.bias_length_mm = measure.bias_width_mm = measure.bias_height_mm = 0;
  std::vector<SceneOutcome> outcomes;
  Progress progress("measure-accuracy", o.scenes);
  for (int64_t i = 0; i < o.scenes; ++i) {
    const SceneKind kind = static_cast<SceneKind>(i % kSceneKinds);
    RandomScene scene = MakeRandomScene(kind, in, measure, o.seed, static_cast<uint64_t>(i));
    scene.noise.sigma_per_m2 = o.sigma;
    outcomes.push_back(EvaluateScene(scene, in, measure));
    progress.Update(i + 1);
    const SceneOutcome& last = outcomes.back();
    if (o.list && last.result != SceneOutcome::kRight)
      std::fprintf(stderr, "scene %lld (%s): %s: %s\n", static_cast<long long>(i),
                   SceneKindName(kind),
                   last.result == SceneOutcome::kWrong          ? "wrong"
                   : last.result == SceneOutcome::kUnmeasurable ? "unmeasurable"
                                                                : "no box",
                   last.note.c_str());
  }
  progress.Finish();
  const std::vector<AccuracyRow> rows = SummarizeAccuracy(outcomes);
  const AccuracyRow& all = rows.back();
  char head[400];
  std::snprintf(
      head, sizeof head,
      "packtree measure-accuracy --scenes %lld --seed %llu --sigma %g%s: synthetic D435 "
      "%dx%d, grid %.0f mm (%d..%d units), snap tolerance %.1f mm, bias (l, w, h) %+.2f %+.2f "
      "%+.2f mm\n\n",
      static_cast<long long>(o.scenes), static_cast<unsigned long long>(o.seed), o.sigma,
      o.calibrate_bias ? " --calibrate-bias" : "", o.width, o.height, o.grid_mm, o.min_units,
      o.max_units, o.tolerance_mm, measure.bias_length_mm, measure.bias_width_mm,
      measure.bias_height_mm);
  std::string text = head + AccuracyMarkdown(rows);
  char bias[200];
  std::snprintf(bias, sizeof bias, "\nmedian signed error (l, w, h): %+.2f %+.2f %+.2f mm%s\n",
                all.bias_l, all.bias_w, all.bias_h,
                o.calibrate_bias ? " (the bias correction to set in MeasureOptions)" : "");
  text += bias;
  if (o.json) {
    nlohmann::json j = {
        {"scenes", o.scenes},
        {"seed", o.seed},
        {"sigma_per_m2", o.sigma},
        {"width", o.width},
        {"height", o.height},
        {"grid_mm", o.grid_mm},
        {"snap_tolerance_mm", o.tolerance_mm},
        {"bias_mm", {measure.bias_length_mm, measure.bias_width_mm, measure.bias_height_mm}},
        {"rows", nlohmann::json::array()}};
    for (const AccuracyRow& r : rows)
      j["rows"].push_back({{"kind", r.kind},
                           {"scenes", r.scenes},
                           {"matched", r.matched},
                           {"l_error_mm", {r.l_median, r.l_p95, r.l_max}},
                           {"w_error_mm", {r.w_median, r.w_p95, r.w_max}},
                           {"h_error_mm", {r.h_median, r.h_p95, r.h_max}},
                           {"median_signed_error_mm", {r.bias_l, r.bias_w, r.bias_h}},
                           {"right", r.right},
                           {"unmeasurable", r.unmeasurable},
                           {"wrong", r.wrong},
                           {"no_box", r.none},
                           {"ms_mean", r.ms_mean}});
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s", text.c_str());
  }
  if (!o.out.empty()) {
    Status st = WriteFileAtomically(o.out, text);
    if (!st.ok()) return Fail(st);
  }
  return 0;
}
#else
int RunMeasureAccuracy(const MeasureAccuracyOptions&) {
  return Fail(FailedPrecondition(
      "measure-accuracy: this packtree was built without deploy/vision (OpenCV core, imgproc, "
      "calib3d and imgcodecs were not found)"));
}
#endif

struct HandEyeOptions {
  std::string captures, intrinsics, out;
  int cols = 9, rows = 6;
  double square_mm = 25;
};

#ifdef PACKTREE_HAVE_VISION
StatusOr<deploy::vision::ChessboardSpec> BoardOf(const HandEyeOptions& o) {
  if (o.cols < 2 || o.rows < 2 || o.cols == o.rows)
    return InvalidArgument(
        "--cols/--rows: at least 2 inner corners each, and not equal (a square "
        "board has no unique corner order)");
  if (!(o.square_mm > 0)) return InvalidArgument("--square-mm must be > 0");
  return deploy::vision::ChessboardSpec{o.cols, o.rows, o.square_mm / 1000.0};
}

int RunHandEye(const HandEyeOptions& o) {
  using namespace packtree::deploy::vision;
  StatusOr<ChessboardSpec> board = BoardOf(o);
  if (!board.ok()) return Fail(board.status());
  StatusOr<Intrinsics> in = ReadIntrinsicsJson(o.intrinsics);
  if (!in.ok()) return Fail(in.status());
  StatusOr<std::vector<HandEyeSample>> samples = ReadHandEyeCaptures(o.captures);
  if (!samples.ok()) return Fail(samples.status());
  StatusOr<HandEyeResult> r = CalibrateHandEye(*samples, *in, *board);
  if (!r.ok()) return Fail(Status(r.status().code(), o.captures + ": " + r.status().message()));
  Status st = WriteHandEyeResult(o.out, *r);
  if (!st.ok()) return Fail(st);
  const Transform& t = r->tool_from_camera;
  std::printf(
      "hand-eye: %d of %zu images used; reprojection %.3f px RMS; board spread %.2f mm; camera at "
      "(%.1f, %.1f, %.1f) mm on the tool; wrote %s\n",
      r->images_used, samples->size(), r->reprojection_rms_px, r->board_spread_mm, t.t.x * 1e3,
      t.t.y * 1e3, t.t.z * 1e3, o.out.c_str());
  for (int k : r->skipped) std::printf("  skipped board_%04d.png: no board found\n", k);
  return 0;
}

int RunHandEyeDemo(const HandEyeOptions& o) {
  using namespace packtree::deploy::vision;
  StatusOr<ChessboardSpec> board = BoardOf(o);
  if (!board.ok()) return Fail(board.status());
  if (Status st = MakeFolder(o.out, "--out"); !st.ok()) return Fail(st);
  const Intrinsics in = D435Intrinsics(640, 480);
  const Transform truth = ExampleToolFromCamera();
  Status w = WriteHandEyeCaptures(
      o.out, SyntheticHandEyeCaptures(in, *board, truth, ExampleBaseFromBoard()));
  if (w.ok()) w = WriteIntrinsicsJson(o.out + "/intrinsics.json", in);
  if (w.ok())
    w = WriteTransformJson(o.out + "/tool_from_camera_truth.json", "tool_from_camera", truth,
                           "the transform the synthetic captures were rendered with");
  if (!w.ok()) return Fail(w);
  std::printf(
      "hand-eye-demo: 8 board captures, intrinsics.json and tool_from_camera_truth.json in %s\n",
      o.out.c_str());
  return 0;
}
#else
int RunHandEye(const HandEyeOptions&) {
  return Fail(FailedPrecondition(
      "calibrate hand-eye: this packtree was built without deploy/vision (OpenCV)"));
}
int RunHandEyeDemo(const HandEyeOptions& o) { return RunHandEye(o); }
#endif

}  // namespace

void AddHandEyeCommands(CLI::App& app, std::function<int()>& run) {
  CLI::App* calibrate = nullptr;
  try {
    calibrate = app.get_subcommand("calibrate");
  } catch (const CLI::OptionNotFound&) {
    calibrate = app.add_subcommand("calibrate", "Write the robot cell's calibration files");
    calibrate->require_subcommand(1);
  }
  auto o = std::make_shared<HandEyeOptions>();
  const auto board_options = [o](CLI::App* cmd) {
    cmd->add_option("--cols", o->cols, "Inner corners along a row of the board")
        ->capture_default_str();
    cmd->add_option("--rows", o->rows, "Inner corners along a column")->capture_default_str();
    cmd->add_option("--square-mm", o->square_mm, "Side of a square (mm)")->capture_default_str();
  };
  auto* he = calibrate->add_subcommand(
      "hand-eye", "The camera-to-tool transform from board captures (OpenCV's hand-eye, Tsai)");
  he->add_option("--captures", o->captures, "Folder of board_<k>.png and board_<k>.json")
      ->required();
  he->add_option("--intrinsics", o->intrinsics, "The camera's intrinsics JSON")->required();
  he->add_option("--out", o->out, "tool_from_camera JSON to write (what `packtree cell` reads)")
      ->required();
  board_options(he);
  he->callback([o, &run] { run = [o] { return RunHandEye(*o); }; });
  auto* demo = calibrate->add_subcommand(
      "hand-eye-demo", "Write synthetic board captures with a known camera-to-tool transform");
  demo->add_option("--out", o->out, "Folder to write")->required();
  board_options(demo);
  demo->callback([o, &run] { run = [o] { return RunHandEyeDemo(*o); }; });
}

void AddMeasureAccuracyCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand(
      "measure-accuracy",
      "Measure boxes in random synthetic depth scenes and print the error table");
  auto opt = std::make_shared<MeasureAccuracyOptions>();
  cmd->add_option("--scenes", opt->scenes, "Number of scenes (the kinds take turns)")
      ->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Seed of the scenes and their noise")->capture_default_str();
  cmd->add_option("--width", opt->width, "Depth image width (D435 field of view)")
      ->capture_default_str();
  cmd->add_option("--height", opt->height, "Depth image height")->capture_default_str();
  cmd->add_option("--grid-mm", opt->grid_mm, "Grid unit (mm)")->capture_default_str();
  cmd->add_option("--min-units", opt->min_units, "Smallest box side (units)")
      ->capture_default_str();
  cmd->add_option("--max-units", opt->max_units, "Largest box side (units)")->capture_default_str();
  cmd->add_option("--tolerance", opt->tolerance_mm, "Snap tolerance (mm)")->capture_default_str();
  cmd->add_option("--sigma", opt->sigma,
                  "Depth noise: sigma = SIGMA * z^2 (metres per metre^2; the D435 spec's 2% RMS "
                  "at 2 m is 0.01)")
      ->capture_default_str();
  cmd->add_flag("--calibrate-bias", opt->calibrate_bias,
                "Measure without the bias correction and print the median signed error (the "
                "correction to configure)");
  cmd->add_flag("--list", opt->list,
                "List every scene not measured right (kind, outcome, reason) on stderr");
  cmd->add_flag("--json", opt->json, "Print one JSON object instead of the table");
  cmd->add_option("--out", opt->out, "Also write the table (markdown) to this file");
  cmd->callback([opt, &run] { run = [opt] { return RunMeasureAccuracy(*opt); }; });
}

}  // namespace packtree::cli
