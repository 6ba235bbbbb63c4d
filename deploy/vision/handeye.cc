#include "deploy/vision/handeye.h"

#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace packtree::deploy::vision {

namespace {

cv::Mat CameraMatrix(const Intrinsics& in) {
  return (cv::Mat_<double>(3, 3) << in.fx, 0, in.ppx, 0, in.fy, in.ppy, 0, 0, 1);
}

cv::Mat RotationMat(const Transform& t) {
  cv::Mat m(3, 3, CV_64F);
  for (int i = 0; i < 9; ++i) m.at<double>(i / 3, i % 3) = t.r[i];
  return m;
}

cv::Mat TranslationMat(const Transform& t) {
  return (cv::Mat_<double>(3, 1) << t.t.x, t.t.y, t.t.z);
}

Transform FromMats(const cv::Mat& r, const cv::Mat& t) {
  Transform out;
  for (int i = 0; i < 9; ++i) out.r[i] = r.at<double>(i / 3, i % 3);
  out.t = {t.at<double>(0), t.at<double>(1), t.at<double>(2)};
  return out;
}

}  // namespace

std::optional<Transform> DetectBoardPose(const GrayImage& image, const Intrinsics& in,
                                         const ChessboardSpec& board, double* reprojection_px) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<size_t>(image.width) * image.height)
    return std::nullopt;
  const cv::Mat gray(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data()));
  const cv::Size pattern(board.cols, board.rows);
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(gray, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return std::nullopt;
  cv::cornerSubPix(gray, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  // The corner order is ambiguous up to a half turn; the outer square beyond the first corner
  // (away from its row and column neighbours) is black on our board (handeye.h).
  const cv::Point2f c0 = corners[0], c1 = corners[1], cc = corners[board.cols];
  const cv::Point2f outer = c0 + 0.5f * ((c0 - c1) + (c0 - cc));
  const int ou = std::clamp(static_cast<int>(std::lround(outer.x)), 0, image.width - 1);
  const int ov = std::clamp(static_cast<int>(std::lround(outer.y)), 0, image.height - 1);
  const cv::Point2f far =
      corners.back() + 0.5f * ((corners.back() - corners[corners.size() - 2]) +
                               (corners.back() - corners[corners.size() - 1 - board.cols]));
  const int fu = std::clamp(static_cast<int>(std::lround(far.x)), 0, image.width - 1);
  const int fv = std::clamp(static_cast<int>(std::lround(far.y)), 0, image.height - 1);
  if (gray.at<uint8_t>(ov, ou) > gray.at<uint8_t>(fv, fu))
    std::reverse(corners.begin(), corners.end());
  std::vector<cv::Point3f> object;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c)
      object.emplace_back(static_cast<float>(c * board.square_m),
                          static_cast<float>(r * board.square_m), 0.0f);
  cv::Mat rvec, tvec;
  const cv::Mat k = CameraMatrix(in), dist = cv::Mat::zeros(1, 5, CV_64F);
  if (!cv::solvePnP(object, corners, k, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE))
    return std::nullopt;
  if (reprojection_px) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object, rvec, tvec, k, dist, projected);
    double sum = 0;
    for (size_t i = 0; i < corners.size(); ++i) {
      const cv::Point2f d = projected[i] - corners[i];
      sum += d.x * d.x + d.y * d.y;
    }
    *reprojection_px = std::sqrt(sum / corners.size());
  }
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  return FromMats(r, tvec);
}

StatusOr<HandEyeResult> CalibrateHandEye(const std::vector<HandEyeSample>& samples,
                                         const Intrinsics& in, const ChessboardSpec& board) {
  PACKTREE_RETURN_IF_ERROR(ValidateIntrinsics(in, "hand-eye intrinsics"));
  HandEyeResult out;
  std::vector<cv::Mat> r_tool, t_tool, r_board, t_board;
  std::vector<Transform> base_from_tool, camera_from_board;
  double sum_sq = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    double rms = 0;
    const std::optional<Transform> pose = DetectBoardPose(samples[i].image, in, board, &rms);
    if (!pose) {
      out.skipped.push_back(static_cast<int>(i));
      continue;
    }
    sum_sq += rms * rms;
    base_from_tool.push_back(samples[i].base_from_tool);
    camera_from_board.push_back(*pose);
    r_tool.push_back(RotationMat(samples[i].base_from_tool));
    t_tool.push_back(TranslationMat(samples[i].base_from_tool));
    r_board.push_back(RotationMat(*pose));
    t_board.push_back(TranslationMat(*pose));
  }
  out.images_used = static_cast<int>(base_from_tool.size());
  if (out.images_used < 3)
    return FailedPrecondition("hand-eye: the board was found in " +
                              std::to_string(out.images_used) + " of " +
                              std::to_string(samples.size()) + " images; at least 3 are needed");
  out.reprojection_rms_px = std::sqrt(sum_sq / out.images_used);
  cv::Mat r_cam, t_cam;
  cv::calibrateHandEye(r_tool, t_tool, r_board, t_board, r_cam, t_cam, cv::CALIB_HAND_EYE_TSAI);
  out.tool_from_camera = FromMats(r_cam, t_cam);
  // The board does not move: base_from_board = base_from_tool * tool_from_camera *
  // camera_from_board must agree over the images.
  std::vector<Vec3> origins;
  Vec3 mean;
  for (size_t i = 0; i < base_from_tool.size(); ++i) {
    origins.push_back((base_from_tool[i] * out.tool_from_camera * camera_from_board[i]).t);
    mean = mean + origins.back();
  }
  mean = (1.0 / origins.size()) * mean;
  for (const Vec3& o : origins)
    out.board_spread_mm = std::max(out.board_spread_mm, Norm(o - mean) * 1e3);
  if (!std::isfinite(out.board_spread_mm) || out.board_spread_mm > 20)
    return FailedPrecondition("hand-eye: inconsistent result (the fixed board moves by " +
                              std::to_string(out.board_spread_mm) +
                              " mm between images): vary the arm's rotation about two axes, "
                              "keep the board fixed");
  return out;
}

Status WriteHandEyeResult(const std::string& path, const HandEyeResult& result) {
  char notes[200];
  std::snprintf(notes, sizeof notes,
                "cv::calibrateHandEye (Tsai) over %d images; corner RMS %.3f px; fixed board "
                "spread %.2f mm",
                result.images_used, result.reprojection_rms_px, result.board_spread_mm);
  return WriteTransformJson(path, "tool_from_camera", result.tool_from_camera, notes);
}

namespace {
bool Exists(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}
}  // namespace

StatusOr<std::vector<HandEyeSample>> ReadHandEyeCaptures(const std::string& dir) {
  std::vector<HandEyeSample> samples;
  for (size_t k = 0;; ++k) {
    const std::string stem = CaptureStem(dir, "board", static_cast<int64_t>(k));
    if (!Exists(stem + ".png")) break;
    HandEyeSample s;
    StatusOr<GrayImage> image = ReadGrayPng(stem + ".png");
    if (!image.ok()) return image.status();
    StatusOr<Transform> pose = ReadTransformJson(stem + ".json", "base_from_tool");
    if (!pose.ok()) return pose.status();
    s.image = std::move(*image);
    s.base_from_tool = *pose;
    samples.push_back(std::move(s));
  }
  if (samples.empty())
    return NotFound(dir + ": no board captures (board_0000.png, board_0000.json, ...)");
  return samples;
}

Status WriteHandEyeCaptures(const std::string& dir, const std::vector<HandEyeSample>& samples) {
  for (size_t k = 0; k < samples.size(); ++k) {
    const std::string stem = CaptureStem(dir, "board", static_cast<int64_t>(k));
    PACKTREE_RETURN_IF_ERROR(WriteGrayPng(stem + ".png", samples[k].image));
    PACKTREE_RETURN_IF_ERROR(
        WriteTransformJson(stem + ".json", "base_from_tool", samples[k].base_from_tool));
  }
  return Status::Ok();
}

}  // namespace packtree::deploy::vision
