#include "deploy/vision/camera.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "core/formats.h"

namespace packtree::deploy::vision {

double Norm(Vec3 a) { return std::sqrt(Dot(a, a)); }

Vec3 Normalized(Vec3 a) {
  const double n = Norm(a);
  PACKTREE_CHECK(n > 0);
  return (1.0 / n) * a;
}

Transform Transform::FromAxisAngle(Vec3 axis, double degrees, Vec3 translation) {
  const Vec3 k = Normalized(axis);
  const double a = degrees * M_PI / 180.0, c = std::cos(a), s = std::sin(a), v = 1 - c;
  Transform out;
  out.r = {c + k.x * k.x * v,       k.x * k.y * v - k.z * s, k.x * k.z * v + k.y * s,
           k.y * k.x * v + k.z * s, c + k.y * k.y * v,       k.y * k.z * v - k.x * s,
           k.z * k.x * v - k.y * s, k.z * k.y * v + k.x * s, c + k.z * k.z * v};
  out.t = translation;
  return out;
}

Vec3 Transform::ApplyLinear(Vec3 v) const {
  return {r[0] * v.x + r[1] * v.y + r[2] * v.z, r[3] * v.x + r[4] * v.y + r[5] * v.z,
          r[6] * v.x + r[7] * v.y + r[8] * v.z};
}

Vec3 Transform::Apply(Vec3 p) const { return ApplyLinear(p) + t; }

Transform Transform::Inverse() const {
  Transform out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.r[i * 3 + j] = r[j * 3 + i];
  out.t = -1.0 * out.ApplyLinear(t);
  return out;
}

Transform operator*(const Transform& a, const Transform& b) {
  Transform out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a.r[i * 3 + k] * b.r[k * 3 + j];
      out.r[i * 3 + j] = s;
    }
  out.t = a.Apply(b.t);
  return out;
}

double MaxAbsDifference(const Transform& a, const Transform& b) {
  double m = std::max({std::abs(a.t.x - b.t.x), std::abs(a.t.y - b.t.y), std::abs(a.t.z - b.t.z)});
  for (int i = 0; i < 9; ++i) m = std::max(m, std::abs(a.r[i] - b.r[i]));
  return m;
}

double RotationDistanceDegrees(const Transform& a, const Transform& b) {
  // trace(a.r^T b.r) = 1 + 2 cos(angle)
  double trace = 0;
  for (int i = 0; i < 9; ++i) trace += a.r[i] * b.r[i];
  const double c = std::clamp((trace - 1) / 2, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

double TranslationDistance(const Transform& a, const Transform& b) { return Norm(a.t - b.t); }

Status ValidateIntrinsics(const Intrinsics& in, const std::string& where) {
  auto bad = [&](const char* field, const std::string& why) {
    return InvalidArgument(where + ": field '" + field + "' " + why);
  };
  if (in.width <= 0 || in.width > 16384) return bad("width", "must be in 1..16384");
  if (in.height <= 0 || in.height > 16384) return bad("height", "must be in 1..16384");
  if (!(in.fx > 0) || !std::isfinite(in.fx)) return bad("fx", "must be > 0");
  if (!(in.fy > 0) || !std::isfinite(in.fy)) return bad("fy", "must be > 0");
  if (!(in.ppx >= 0 && in.ppx <= in.width)) return bad("ppx", "must lie inside the image width");
  if (!(in.ppy >= 0 && in.ppy <= in.height)) return bad("ppy", "must lie inside the image height");
  if (!(in.depth_scale > 0) || !std::isfinite(in.depth_scale))
    return bad("depth_scale", "must be > 0 (metres per depth unit)");
  return Status::Ok();
}

Intrinsics D435Intrinsics(int width, int height) {
  Intrinsics in;
  in.width = width;
  in.height = height;
  in.fx = in.fy = 0.5 * height / std::tan(29.0 * M_PI / 180.0);  // the 58 degree vertical view
  in.ppx = 0.5 * (width - 1);
  in.ppy = 0.5 * (height - 1);
  return in;
}

Vec3 Deproject(const Intrinsics& in, double u, double v, double depth_m) {
  return {(u - in.ppx) / in.fx * depth_m, (v - in.ppy) / in.fy * depth_m, depth_m};
}

void Project(const Intrinsics& in, Vec3 p, double* u, double* v) {
  *u = p.x / p.z * in.fx + in.ppx;
  *v = p.y / p.z * in.fy + in.ppy;
}

namespace {

StatusOr<nlohmann::json> ReadJsonFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) return IoError(path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  nlohmann::json j = nlohmann::json::parse(ss.str(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgument(path + ": not valid JSON");
  if (!j.is_object()) return InvalidArgument(path + ": expected a JSON object");
  return j;
}

Status NumberField(const nlohmann::json& j, const std::string& path, const char* field,
                   double* out) {
  auto it = j.find(field);
  if (it == j.end()) return InvalidArgument(path + ": missing field '" + field + "'");
  if (!it->is_number()) return InvalidArgument(path + ": field '" + field + "' must be a number");
  *out = it->get<double>();
  return Status::Ok();
}

Status IntField(const nlohmann::json& j, const std::string& path, const char* field, int* out) {
  double v = 0;
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, field, &v));
  if (v != std::floor(v) || std::abs(v) > 1e9)
    return InvalidArgument(path + ": field '" + field + "' must be an integer");
  *out = static_cast<int>(v);
  return Status::Ok();
}

}  // namespace

StatusOr<Intrinsics> ReadIntrinsicsJson(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(nlohmann::json j, ReadJsonFile(path));
  Intrinsics in;
  PACKTREE_RETURN_IF_ERROR(IntField(j, path, "width", &in.width));
  PACKTREE_RETURN_IF_ERROR(IntField(j, path, "height", &in.height));
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, "fx", &in.fx));
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, "fy", &in.fy));
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, "ppx", &in.ppx));
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, "ppy", &in.ppy));
  PACKTREE_RETURN_IF_ERROR(NumberField(j, path, "depth_scale", &in.depth_scale));
  PACKTREE_RETURN_IF_ERROR(ValidateIntrinsics(in, path));
  return in;
}

Status WriteIntrinsicsJson(const std::string& path, const Intrinsics& in) {
  PACKTREE_RETURN_IF_ERROR(ValidateIntrinsics(in, path));
  nlohmann::json j = {{"width", in.width},
                      {"height", in.height},
                      {"fx", in.fx},
                      {"fy", in.fy},
                      {"ppx", in.ppx},
                      {"ppy", in.ppy},
                      {"depth_scale", in.depth_scale}};
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

StatusOr<Transform> ReadTransformJson(const std::string& path, const std::string& field) {
  PACKTREE_ASSIGN_OR_RETURN(nlohmann::json j, ReadJsonFile(path));
  const std::string at = path + ": field '" + field + "'";
  auto it = j.find(field);
  if (it == j.end()) return InvalidArgument(path + ": missing field '" + field + "'");
  const nlohmann::json& m = *it;
  if (!m.is_array() || m.size() != 4)
    return InvalidArgument(at + " must be a 4x4 matrix (4 rows of 4 numbers)");
  double a[4][4];
  for (int i = 0; i < 4; ++i) {
    if (!m[i].is_array() || m[i].size() != 4)
      return InvalidArgument(at + " row " + std::to_string(i) + " must hold 4 numbers");
    for (int k = 0; k < 4; ++k) {
      if (!m[i][k].is_number() || !std::isfinite(m[i][k].get<double>()))
        return InvalidArgument(at + " row " + std::to_string(i) + " entry " + std::to_string(k) +
                               " is not a finite number");
      a[i][k] = m[i][k].get<double>();
    }
  }
  if (a[3][0] != 0 || a[3][1] != 0 || a[3][2] != 0 || a[3][3] != 1)
    return InvalidArgument(at + ": the last row must be [0, 0, 0, 1]");
  Transform t;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) t.r[i * 3 + k] = a[i][k];
  t.t = {a[0][3], a[1][3], a[2][3]};
  // r r^T = I and det r = +1: a rigid transform in metres.
  double worst = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      double s = 0;
      for (int c = 0; c < 3; ++c) s += t.r[i * 3 + c] * t.r[k * 3 + c];
      worst = std::max(worst, std::abs(s - (i == k ? 1.0 : 0.0)));
    }
  const double det = Dot(t.Column(0), Cross(t.Column(1), t.Column(2)));
  if (worst > 1e-6 || det < 0)
    return InvalidArgument(at + ": the rotation is not orthonormal with determinant +1");
  return t;
}

Status WriteTransformJson(const std::string& path, const std::string& field, const Transform& t,
                          const std::string& notes) {
  nlohmann::json m = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    const double ti = i == 0 ? t.t.x : i == 1 ? t.t.y : t.t.z;
    m.push_back({t.r[i * 3], t.r[i * 3 + 1], t.r[i * 3 + 2], ti});
  }
  m.push_back({0.0, 0.0, 0.0, 1.0});
  nlohmann::json j = {{field, m}};
  if (!notes.empty()) j["notes"] = notes;
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

StatusOr<DepthImage> ReadDepthPng(const std::string& path, const Intrinsics& in) {
  cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (m.empty()) return IoError(path + ": cannot read the image");
  if (m.type() != CV_16UC1) return InvalidArgument(path + ": not a 16-bit single-channel image");
  if (m.cols != in.width || m.rows != in.height)
    return InvalidArgument(path + ": image is " + std::to_string(m.cols) + "x" +
                           std::to_string(m.rows) + ", the intrinsics say " +
                           std::to_string(in.width) + "x" + std::to_string(in.height));
  DepthImage out;
  out.intrinsics = in;
  out.depth.resize(static_cast<size_t>(in.width) * in.height);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      out.depth[static_cast<size_t>(r) * in.width + c] = m.at<uint16_t>(r, c);
  return out;
}

namespace {
// `m` as a PNG file, written atomically.
Status WritePng(const std::string& path, const cv::Mat& m) {
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".png", m, bytes)) return IoError(path + ": PNG encoding failed");
  return WriteFileAtomically(path, std::string(bytes.begin(), bytes.end()));
}
}  // namespace

Status WriteDepthPng(const std::string& path, const DepthImage& image) {
  const Intrinsics& in = image.intrinsics;
  return WritePng(
      path, cv::Mat(in.height, in.width, CV_16UC1, const_cast<uint16_t*>(image.depth.data())));
}

std::string CaptureStem(const std::string& dir, const std::string& stem, int64_t k) {
  char index[24];
  std::snprintf(index, sizeof index, "_%04lld", static_cast<long long>(k));
  return dir + "/" + stem + index;
}

StatusOr<GrayImage> ReadGrayPng(const std::string& path) {
  cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (m.empty()) return IoError(path + ": cannot read the image");
  GrayImage out{m.cols, m.rows, {}};
  out.pixels.resize(static_cast<size_t>(m.cols) * m.rows);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      out.pixels[static_cast<size_t>(r) * m.cols + c] = m.at<uint8_t>(r, c);
  return out;
}

Status WriteGrayPng(const std::string& path, const GrayImage& image) {
  if (image.pixels.size() != static_cast<size_t>(image.width) * image.height || image.width <= 0)
    return InvalidArgument(path + ": the gray image's size does not match its pixels");
  return WritePng(
      path, cv::Mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data())));
}

}  // namespace packtree::deploy::vision
