// The measurement's accuracy on random synthetic scenes (`packtree measure-accuracy`,
// docs/deploy_vision.md): scene generation by kind, one scene's outcome against its truth, and
// the summary table.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "deploy/vision/camera.h"
#include "deploy/vision/measure.h"
#include "deploy/vision/synthetic.h"

namespace packtree::deploy::vision {

enum class SceneKind {
  kSingle,    // one box, random yaw
  kTouching,  // two boxes face to face (same yaw, different heights)
  kStacked,   // a smaller box on a larger one, inset by >= 10 mm on every side
  kClutter,   // 3..5 boxes apart, sometimes one cut by the image border
  kOffGrid,   // one box with a side 8..12 mm off the grid: must be reported unmeasurable
};
inline constexpr int kSceneKinds = 5;
const char* SceneKindName(SceneKind kind);

// One random scene: the boxes on a tilted table (up to 5 degrees), the arm pose at capture (the
// tool 0.50..0.60 m above the table, turned and tilted a little), the noise's seed.
struct RandomScene {
  SceneKind kind = SceneKind::kSingle;
  SyntheticScene scene;
  CaptureContext capture;
  NoiseModel noise;
};
// Box sides are grid multiples of options.grid_mm in options.min_units..max_units (off-grid
// scenes excepted). Deterministic in (seed, index).
RandomScene MakeRandomScene(SceneKind kind, const Intrinsics& in, const MeasureOptions& options,
                            uint64_t seed, uint64_t index);

struct SceneOutcome {
  enum Result { kRight, kWrong, kUnmeasurable, kNone };
  SceneKind kind = SceneKind::kSingle;
  // kRight: snapped to the true size (or, for an off-grid box, reported unmeasurable);
  // kWrong: snapped to another size, or the grasp point is on no box's top;
  // kUnmeasurable: a grid box reported unmeasurable; kNone: no box chosen (an error).
  Result result = kNone;
  double error_l_mm = 0, error_w_mm = 0, error_h_mm = 0;  // measured - truth (when matched)
  bool matched = false;
  double ms = 0;     // the measurement's wall time
  std::string note;  // the error or the unmeasurable reason
};
// Renders, measures with `options` and compares with the box under the grasp point.
SceneOutcome EvaluateScene(const RandomScene& scene, const Intrinsics& in,
                           const MeasureOptions& options);

struct AccuracyRow {
  std::string kind;  // a SceneKindName or "all"
  int scenes = 0, matched = 0;
  double l_median = 0, l_p95 = 0, l_max = 0;  // |error| (mm) over the matched scenes
  double w_median = 0, w_p95 = 0, w_max = 0;
  double h_median = 0, h_p95 = 0, h_max = 0;
  double right = 0, unmeasurable = 0, wrong = 0, none = 0;  // shares of the scenes
  double bias_l = 0, bias_w = 0, bias_h = 0;                // median signed error (mm)
  double ms_mean = 0;
};
// One row per kind present, then "all".
std::vector<AccuracyRow> SummarizeAccuracy(const std::vector<SceneOutcome>& outcomes);
std::string AccuracyMarkdown(const std::vector<AccuracyRow>& rows);

}  // namespace packtree::deploy::vision
