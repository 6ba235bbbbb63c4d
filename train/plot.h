// Training curves drawn with OpenCV (optional, see WriteCurvePng): utilization (training episodes
// and greedy validation) against environment steps and against wall time, side by side.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace packtree::train {

struct CurvePoint {
  int64_t env_steps = 0;
  double wall_seconds = 0;
  double train_utilization = 0;
  double validation = -1;  // < 0: not measured at this point
};

// The header of a train_log.csv (written by the trainer, docs/training.md).
inline constexpr const char* kTrainLogHeader =
    "update,env_steps,wall_s,steps_per_s,train_uti,val_uti,best_val_uti,policy_loss,value_loss,"
    "entropy,approx_kl,bc_coef,diffusion_loss,proposal_feasible,proposal_novel,proposal_picked,"
    "proposals_joined";

// One data row of a train_log.csv (docs/training.md): its update number and the point (columns
// env_steps, wall_s, train_uti, val_uti). False when the line is not such a row.
bool ParseCurveRow(const std::string& line, int64_t* update, CurvePoint* point);
// Every row of a train_log.csv; an error names the file and the line that is not a row.
StatusOr<std::vector<CurvePoint>> ReadCurveCsv(const std::string& path);

// Writes a PNG (atomically); `title` goes in the caption. Several runs can be overlaid with
// WriteCurvesPng (one colour each, labels in the legend). In a build without OpenCV
// (PACKTREE_WITH_OPENCV=OFF) WriteCurvePng, the trainer's curve, prints that the PNG is skipped
// and returns OK (the train_log.csv holds the same data); WriteCurvesPng returns
// FailedPrecondition.
Status WriteCurvePng(const std::string& path, const std::string& title,
                     const std::vector<CurvePoint>& points);
Status WriteCurvesPng(const std::string& path, const std::string& title,
                      const std::vector<std::string>& labels,
                      const std::vector<std::vector<CurvePoint>>& runs);

}  // namespace packtree::train
