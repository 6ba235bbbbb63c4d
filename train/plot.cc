#include "train/plot.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#ifdef PACKTREE_HAVE_OPENCV  // PACKTREE_WITH_OPENCV (train/CMakeLists.txt)
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

namespace packtree::train {

#ifdef PACKTREE_HAVE_OPENCV
namespace {

const cv::Scalar kColours[] = {{200, 80, 30},  {40, 140, 40}, {30, 30, 200},
                               {160, 40, 160}, {0, 140, 200}, {90, 90, 90}};

void Panel(cv::Mat& img, cv::Rect r, const char* xlabel, bool by_time,
           const std::vector<std::vector<CurvePoint>>& runs) {
  cv::rectangle(img, r, {0, 0, 0}, 1);
  double xmax = 1e-9, ymin = 1.0, ymax = 0.0;
  for (const auto& run : runs)
    for (const auto& p : run) {
      xmax = std::max(xmax, by_time ? p.wall_seconds : static_cast<double>(p.env_steps));
      for (double y : {p.train_utilization, p.validation})
        if (y > 0) {
          ymin = std::min(ymin, y);
          ymax = std::max(ymax, y);
        }
    }
  if (ymax <= ymin) {
    ymin = 0;
    ymax = 1;
  }
  ymin = std::max(0.0, ymin - 0.02);
  ymax = std::min(1.0, ymax + 0.02);
  auto px = [&](double x, double y) {
    return cv::Point(
        r.x + static_cast<int>(x / xmax * (r.width - 1)),
        r.y + r.height - 1 - static_cast<int>((y - ymin) / (ymax - ymin) * (r.height - 1)));
  };
  char buf[64];
  for (int k = 0; k <= 4; ++k) {  // y grid and labels (utilization %)
    const double y = ymin + (ymax - ymin) * k / 4;
    cv::line(img, px(0, y), px(xmax, y), {225, 225, 225}, 1);
    std::snprintf(buf, sizeof buf, "%.0f%%", 100 * y);
    cv::putText(img, buf, {r.x - 42, px(0, y).y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1);
  }
  std::snprintf(buf, sizeof buf, by_time ? "%.0f s" : "%.3g", xmax);
  cv::putText(img, buf, {r.x + r.width - 60, r.y + r.height + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              {0, 0, 0}, 1);
  cv::putText(img, xlabel, {r.x + r.width / 2 - 60, r.y + r.height + 32}, cv::FONT_HERSHEY_SIMPLEX,
              0.45, {0, 0, 0}, 1);
  for (size_t k = 0; k < runs.size(); ++k) {
    const cv::Scalar c = kColours[k % 6];
    cv::Point prev_t(-1, -1), prev_v(-1, -1);
    for (const auto& p : runs[k]) {
      const double x = by_time ? p.wall_seconds : static_cast<double>(p.env_steps);
      if (p.train_utilization > 0) {
        const cv::Point q = px(x, p.train_utilization);
        if (prev_t.x >= 0)
          cv::line(img, prev_t, q, c * 0.5 + cv::Scalar(128, 128, 128), 1, cv::LINE_AA);
        prev_t = q;
      }
      if (p.validation > 0) {
        const cv::Point q = px(x, p.validation);
        if (prev_v.x >= 0) cv::line(img, prev_v, q, c, 2, cv::LINE_AA);
        cv::circle(img, q, 2, c, -1);
        prev_v = q;
      }
    }
  }
}

}  // namespace
#endif  // PACKTREE_HAVE_OPENCV

bool ParseCurveRow(const std::string& line, int64_t* update, CurvePoint* point) {
  long long u = 0, steps = 0;
  double wall = 0, rate = 0, train = 0, val = -1;
  if (std::sscanf(line.c_str(), "%lld,%lld,%lf,%lf,%lf,%lf", &u, &steps, &wall, &rate, &train,
                  &val) != 6)
    return false;
  *update = u;
  *point = {steps, wall, train, val};
  return true;
}

StatusOr<std::vector<CurvePoint>> ReadCurveCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open the training log");
  std::string line;
  // The first columns are the ones read; later columns may grow.
  if (!std::getline(in, line) || line.rfind("update,env_steps,", 0) != 0)
    return InvalidArgument(path + ":1: not a train_log.csv header (update,env_steps,...)");
  std::vector<CurvePoint> points;
  for (int64_t row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    int64_t update = 0;
    CurvePoint p;
    if (!ParseCurveRow(line, &update, &p))
      return InvalidArgument(path + ":" + std::to_string(row) + ": not a train_log.csv row");
    points.push_back(p);
  }
  return points;
}

Status WriteCurvesPng(const std::string& path, const std::string& title,
                      const std::vector<std::string>& labels,
                      const std::vector<std::vector<CurvePoint>>& runs) {
#ifndef PACKTREE_HAVE_OPENCV
  return FailedPrecondition(path +
                            ": not written, this build has no OpenCV (PACKTREE_WITH_OPENCV=OFF)");
#else
  cv::Mat img(420, 1000, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, title, {20, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  Panel(img, {60, 50, 420, 300}, "environment steps", false, runs);
  Panel(img, {560, 50, 420, 300}, "wall time", true, runs);
  // The legend shares the bottom rows with the note at x = 560: labels left to right, wrapped to
  // a second row when the next one would run into the note.
  int lx = 60, ly = 392;
  for (size_t k = 0; k < labels.size(); ++k) {
    int baseline = 0;
    const int width =
        cv::getTextSize(labels[k], cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline).width + 30;
    if (lx > 60 && lx + width > 550) {
      lx = 60;
      ly += 18;
    }
    cv::line(img, {lx, ly - 4}, {lx + 24, ly - 4}, kColours[k % 6], 2);
    cv::putText(img, labels[k], {lx + 30, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1,
                cv::LINE_AA);
    lx += width + 24;
  }
  cv::putText(img, "thick: greedy validation utilization, thin: training episodes", {560, 395},
              cv::FONT_HERSHEY_SIMPLEX, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
  const std::string tmp = path + ".tmp.png";
  if (!cv::imwrite(tmp, img)) return IoError(path + ": cannot write the PNG");
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return IoError(path + ": cannot rename the PNG into place");
  }
  return Status::Ok();
#endif
}

Status WriteCurvePng(const std::string& path, const std::string& title,
                     const std::vector<CurvePoint>& points) {
#ifndef PACKTREE_HAVE_OPENCV
  std::fprintf(stderr,
               "%s: skipped, this build has no OpenCV (PACKTREE_WITH_OPENCV=OFF); the training log "
               "CSV holds the same curve\n",
               path.c_str());
  return Status::Ok();
#else
  return WriteCurvesPng(path, title, {title}, {points});
#endif
}

}  // namespace packtree::train
