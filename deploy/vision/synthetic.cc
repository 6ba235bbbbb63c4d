#include "deploy/vision/synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/random.h"

namespace packtree::deploy::vision {

namespace {

// The ray parameter (= depth, since the camera-frame direction has z = 1) where the ray
// o + t d enters the axis-aligned box |p| <= half, or infinity.
double HitBox(Vec3 o, Vec3 d, Vec3 half) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  const double oc[3] = {o.x, o.y, o.z}, dc[3] = {d.x, d.y, d.z}, hc[3] = {half.x, half.y, half.z};
  for (int k = 0; k < 3; ++k) {
    if (std::abs(dc[k]) < 1e-15) {
      if (std::abs(oc[k]) > hc[k]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double a = (-hc[k] - oc[k]) / dc[k], b = (hc[k] - oc[k]) / dc[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return std::numeric_limits<double>::infinity();
  }
  return t0 > 0 ? t0 : std::numeric_limits<double>::infinity();
}

}  // namespace

std::vector<double> RenderExactDepth(const Intrinsics& in, const Transform& base_from_camera,
                                     const SyntheticScene& scene) {
  const Transform plane_from_camera = scene.base_from_plane.Inverse() * base_from_camera;
  // Each box's frame: centre of the box, x along l.
  std::vector<Transform> box_from_plane;
  std::vector<Vec3> half;
  for (const SyntheticBox& b : scene.boxes) {
    const Transform plane_from_box =
        Transform::FromAxisAngle({0, 0, 1}, b.yaw_deg, {b.x, b.y, b.bottom + 0.5 * b.h});
    box_from_plane.push_back(plane_from_box.Inverse());
    half.push_back({0.5 * b.l, 0.5 * b.w, 0.5 * b.h});
  }
  const Vec3 origin = plane_from_camera.Apply({0, 0, 0});
  std::vector<double> depth(static_cast<size_t>(in.width) * in.height, 0.0);
  for (int r = 0; r < in.height; ++r)
    for (int c = 0; c < in.width; ++c) {
      const Vec3 dir = plane_from_camera.ApplyLinear(Deproject(in, c, r, 1.0));
      double best = std::numeric_limits<double>::infinity();
      if (dir.z < 0) best = -origin.z / dir.z;  // the plane z = 0 (seen from above)
      for (size_t k = 0; k < box_from_plane.size(); ++k) {
        const double t =
            HitBox(box_from_plane[k].Apply(origin), box_from_plane[k].ApplyLinear(dir), half[k]);
        best = std::min(best, t);
      }
      if (std::isfinite(best) && best > 0) depth[static_cast<size_t>(r) * in.width + c] = best;
    }
  return depth;
}

DepthImage RenderDepth(const Intrinsics& in, const Transform& base_from_camera,
                       const SyntheticScene& scene, const NoiseModel& noise) {
  const std::vector<double> exact = RenderExactDepth(in, base_from_camera, scene);
  Rng rng(noise.seed, noise.stream);
  DepthImage out;
  out.intrinsics = in;
  out.depth.assign(exact.size(), 0);
  const int w = in.width, h = in.height;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const size_t i = static_cast<size_t>(r) * w + c;
      const double z = exact[i];
      // Draw every random number for every pixel so one pixel's fate does not shift the others'.
      const double gauss = rng.Normal(), drop = rng.NextDouble(), edge = rng.NextDouble();
      const double fly = rng.NextDouble(), mix = rng.NextDouble();
      if (z <= 0) continue;
      bool at_edge = false;
      double across = z;  // the neighbour across the largest jump
      const int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
      for (int k = 0; k < 4; ++k) {
        const int rr = r + dr[k], cc = c + dc[k];
        if (rr < 0 || rr >= h || cc < 0 || cc >= w) continue;
        const double zn = exact[static_cast<size_t>(rr) * w + cc];
        if (zn <= 0 || std::abs(zn - z) > noise.edge_jump_m) at_edge = true;
        if (zn > 0 && std::abs(zn - z) > std::abs(across - z)) across = zn;
      }
      if (drop < noise.dropout || (at_edge && edge < noise.edge_dropout)) continue;
      const double surface = at_edge && fly < noise.flying_pixel ? z + mix * (across - z) : z;
      const double zn = surface + gauss * noise.sigma_per_m2 * z * z;
      const double units = std::round(zn / in.depth_scale);
      if (units >= 1 && units <= 65535) out.depth[i] = static_cast<uint16_t>(units);
    }
  return out;
}

GrayImage RenderChessboard(const Intrinsics& in, const Transform& camera_from_board,
                           const ChessboardSpec& board, int supersample) {
  const Transform board_from_camera = camera_from_board.Inverse();
  const Vec3 origin = board_from_camera.Apply({0, 0, 0});
  const double s = board.square_m;
  GrayImage out;
  out.width = in.width;
  out.height = in.height;
  out.pixels.assign(static_cast<size_t>(in.width) * in.height, 0);
  const int n = std::max(1, supersample);
  for (int r = 0; r < in.height; ++r)
    for (int c = 0; c < in.width; ++c) {
      double sum = 0;
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
          const double u = c - 0.5 + (b + 0.5) / n, v = r - 0.5 + (a + 0.5) / n;
          const Vec3 dir = board_from_camera.ApplyLinear(Deproject(in, u, v, 1.0));
          double value = 110;  // the background
          if (std::abs(dir.z) > 1e-12) {
            const double t = -origin.z / dir.z;
            if (t > 0) {
              const Vec3 p = origin + t * dir;
              // squares -1..cols-1 by -1..rows-1, the white margin one more square around them
              const double qx = std::floor(p.x / s), qy = std::floor(p.y / s);
              if (qx >= -2 && qx <= board.cols && qy >= -2 && qy <= board.rows) {
                value = 235;
                const bool square =
                    qx >= -1 && qx <= board.cols - 1 && qy >= -1 && qy <= board.rows - 1;
                if (square && (static_cast<int64_t>(qx + qy) % 2 == 0)) value = 25;
              }
            }
          }
          sum += value;
        }
      out.pixels[static_cast<size_t>(r) * in.width + c] =
          static_cast<uint8_t>(std::lround(sum / (n * n)));
    }
  return out;
}

Transform LookAt(Vec3 eye, Vec3 target, double roll_deg) {
  const Vec3 z = Normalized(target - eye);
  const Vec3 x0 = Normalized(Cross({0, -1, 0}, z));  // the image's x roughly along base x
  const Vec3 y0 = Cross(z, x0);
  const double a = roll_deg * M_PI / 180;
  const Vec3 x = std::cos(a) * x0 + std::sin(a) * y0, y = Cross(z, x);
  Transform t;
  t.r = {x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z};
  t.t = eye;
  return t;
}

Transform ExampleBaseFromBoard() {
  return Transform::FromAxisAngle({1, 0, 0}, 180, {0.35, 0.1, 0.0});
}

std::vector<HandEyeSample> SyntheticHandEyeCaptures(const Intrinsics& in,
                                                    const ChessboardSpec& board,
                                                    const Transform& tool_from_camera,
                                                    const Transform& base_from_board) {
  // The centre of the inner corners.
  const Vec3 centre = base_from_board.Apply(
      {(board.cols - 1) * board.square_m / 2, (board.rows - 1) * board.square_m / 2, 0});
  // Camera offsets from the board's centre (m) and rolls (degrees).
  static constexpr double kPoses[8][4] = {{0.00, 0.00, 0.40, 0},    {0.10, 0.00, 0.38, 20},
                                          {-0.10, 0.02, 0.42, -15}, {0.00, 0.12, 0.40, 35},
                                          {0.02, -0.12, 0.36, -30}, {0.08, 0.08, 0.45, 10},
                                          {-0.08, -0.08, 0.40, 50}, {0.12, -0.05, 0.42, -45}};
  std::vector<HandEyeSample> samples;
  for (const auto& p : kPoses) {
    const Transform base_from_camera = LookAt(centre + Vec3{p[0], p[1], p[2]}, centre, p[3]);
    HandEyeSample s;
    s.base_from_tool = base_from_camera * tool_from_camera.Inverse();
    s.image = RenderChessboard(in, base_from_camera.Inverse() * base_from_board, board);
    samples.push_back(std::move(s));
  }
  return samples;
}

Transform ExampleToolFromCamera() {
  // A slight mounting rotation (1.5 degrees about an oblique axis) so the tests do not rely on
  // an axis-aligned mount.
  return Transform::FromAxisAngle({0.3, 1, 0.2}, 1.5, {0.0, -0.060, 0.040});
}

Transform DownwardToolPose(Vec3 tool_position, double yaw_deg, double tilt_deg) {
  const Transform down = Transform::FromAxisAngle({1, 0, 0}, 180);  // tool z = base -z
  const Transform yaw = Transform::FromAxisAngle({0, 0, 1}, yaw_deg);
  const Transform tilt = Transform::FromAxisAngle({1, 0, 0}, tilt_deg);
  Transform out = tilt * yaw * down;
  out.t = tool_position;
  return out;
}

}  // namespace packtree::deploy::vision
