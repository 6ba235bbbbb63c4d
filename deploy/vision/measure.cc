#include "deploy/vision/measure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/random.h"

namespace packtree::deploy::vision {

namespace {

double Median(std::vector<double> v) {
  PACKTREE_CHECK(!v.empty());
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

std::string Mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f mm", v);
  return buf;
}

// The least-squares plane through `points` (their centroid, normal the smallest eigenvector of
// their covariance), oriented so that normal . up > 0.
Plane LeastSquaresPlane(const std::vector<Vec3>& points, Vec3 up) {
  Vec3 mean;
  for (const Vec3& p : points) mean = mean + p;
  mean = (1.0 / points.size()) * mean;
  cv::Matx33d cov = cv::Matx33d::zeros();
  for (const Vec3& p : points) {
    const Vec3 d = p - mean;
    const double v[3] = {d.x, d.y, d.z};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) cov(i, j) += v[i] * v[j];
  }
  cv::Mat values, vectors;
  cv::eigen(cv::Mat(cov), values, vectors);  // eigenvalues in descending order
  Vec3 n{vectors.at<double>(2, 0), vectors.at<double>(2, 1), vectors.at<double>(2, 2)};
  n = Normalized(n);
  if (Dot(n, up) < 0) n = -1.0 * n;
  Plane plane;
  plane.normal = n;
  plane.offset = -Dot(n, mean);
  return plane;
}

}  // namespace

StatusOr<Plane> FitPlane(const std::vector<Vec3>& points, Vec3 up, const MeasureOptions& options) {
  if (points.size() < 3) return FailedPrecondition("plane fit: fewer than 3 valid depth pixels");
  up = Normalized(up);
  const double threshold = options.plane_inlier_mm * 1e-3;
  const double min_cos = std::cos(options.max_plane_tilt_deg * M_PI / 180.0);
  // Score hypotheses on a fixed subsample (every step-th point) to bound the cost.
  const size_t step = std::max<size_t>(1, points.size() / 20000);
  Rng rng(options.seed, /*stream=*/0x504c414e45);  // "PLANE"
  Plane best;
  int best_count = -1;
  const uint64_t n = points.size();
  for (int it = 0; it < options.ransac_iterations; ++it) {
    const Vec3 a = points[rng.Below(n)], b = points[rng.Below(n)], c = points[rng.Below(n)];
    Vec3 normal = Cross(b - a, c - a);
    if (Norm(normal) < 1e-12) continue;
    normal = Normalized(normal);
    if (Dot(normal, up) < 0) normal = -1.0 * normal;
    if (Dot(normal, up) < min_cos) continue;
    const double offset = -Dot(normal, a);
    int count = 0;
    for (size_t i = 0; i < points.size(); i += step)
      count += std::abs(Dot(normal, points[i]) + offset) <= threshold;
    if (count > best_count) {
      best_count = count;
      best.normal = normal;
      best.offset = offset;
    }
  }
  if (best_count < 3)
    return FailedPrecondition("plane fit: no plane within " +
                              std::to_string(static_cast<int>(options.max_plane_tilt_deg)) +
                              " degrees of the base's up direction");
  // Least squares on the inliers, twice (the second pass with the refined plane's inliers).
  for (int round = 0; round < 2; ++round) {
    std::vector<Vec3> inliers;
    for (const Vec3& p : points)
      if (std::abs(best.Height(p)) <= threshold) inliers.push_back(p);
    if (inliers.size() < 3) break;
    best = LeastSquaresPlane(inliers, up);
    best.inliers = static_cast<int>(inliers.size());
  }
  return best;
}

void NormalizeRect(double rect_width, double rect_height, double rect_angle_deg, double* length,
                   double* width, double* yaw_deg) {
  double yaw = rect_angle_deg;  // the direction of the `width` side
  if (rect_width >= rect_height) {
    *length = rect_width;
    *width = rect_height;
  } else {
    *length = rect_height;
    *width = rect_width;
    yaw += 90;
  }
  yaw = std::fmod(yaw, 180.0);
  if (yaw < 0) yaw += 180;
  if (yaw >= 180) yaw -= 180;
  *yaw_deg = yaw;
}

Snap SnapToGrid(double side_mm, const char* side_name, const MeasureOptions& options) {
  Snap out;
  const long k = std::lround(side_mm / options.grid_mm);
  const long clamped = std::clamp<long>(k, options.min_units, options.max_units);
  const double off = side_mm - clamped * options.grid_mm;
  if (std::abs(off) <= options.snap_tolerance_mm) {
    out.units = static_cast<int>(clamped);
    return out;
  }
  out.reason = std::string(side_name) + " " + Mm(side_mm) + " is " + Mm(std::abs(off)) +
               " from the nearest grid size (" + std::to_string(clamped) +
               " units = " + Mm(clamped * options.grid_mm) + "; tolerance " +
               Mm(options.snap_tolerance_mm) + ")";
  return out;
}

namespace {

// Everything the pipeline knows about one depth pixel.
struct PixelPoint {
  Vec3 camera;     // metres
  double x, y, h;  // plane frame, mm (h = height above the plane)
  int row, col;
  int cell;  // top-view cell index
};

// The top-view height map over the plane frame: each cell's median height (mm), NaN if empty.
struct HeightMap {
  double x0 = 0, y0 = 0, cell = 2;
  int nx = 0, ny = 0;
  std::vector<double> top;  // (nx * ny), index ix * ny + iy
  int Index(double x, double y) const {
    const int ix = std::clamp(static_cast<int>((x - x0) / cell), 0, nx - 1);
    const int iy = std::clamp(static_cast<int>((y - y0) / cell), 0, ny - 1);
    return ix * ny + iy;
  }
};

// Cells within Chebyshev distance [r1, r2] of `comp` (8-connected breadth-first steps).
std::vector<int> Ring(const HeightMap& map, const std::vector<int>& comp, int r1, int r2) {
  std::vector<int> dist(map.top.size(), -1);
  std::deque<int> queue;
  for (int c : comp) {
    dist[c] = 0;
    queue.push_back(c);
  }
  std::vector<int> ring;
  while (!queue.empty()) {
    const int c = queue.front();
    queue.pop_front();
    if (dist[c] >= r1) ring.push_back(c);
    if (dist[c] == r2) continue;
    const int ix = c / map.ny, iy = c % map.ny;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const int jx = ix + dx, jy = iy + dy;
        if (jx < 0 || jy < 0 || jx >= map.nx || jy >= map.ny) continue;
        const int j = jx * map.ny + jy;
        if (dist[j] >= 0) continue;
        dist[j] = dist[c] + 1;
        queue.push_back(j);
      }
  }
  return ring;
}

struct Face {
  int comp = -1;                            // its cells: comps[comp]
  double level = 0, length = 0, width = 0;  // mm, unbiased; length >= width
  cv::RotatedRect rect;                     // minAreaRect in the plane frame (mm)
  Segment segment;
  bool cut = false, higher_neighbour = false, stacked = false, reachable = true;
  std::string ambiguity;  // why its support is unknown (then it is unmeasurable)
  Vec3 top_centre_base;
};

}  // namespace

StatusOr<MeasuredBox> MeasureNextBox(const DepthImage& image, const CaptureContext& capture,
                                     const MeasureOptions& options) {
  const Intrinsics& in = image.intrinsics;
  PACKTREE_RETURN_IF_ERROR(ValidateIntrinsics(in, "depth image intrinsics"));
  if (image.depth.size() != static_cast<size_t>(in.width) * in.height)
    return InvalidArgument("depth image: " + std::to_string(image.depth.size()) +
                           " pixels, the intrinsics say " + std::to_string(in.width) + "x" +
                           std::to_string(in.height));
  const Transform base_from_camera = capture.BaseFromCamera();
  const Transform camera_from_base = base_from_camera.Inverse();

  // 1. Deproject every valid pixel.
  std::vector<PixelPoint> px;
  std::vector<Vec3> cloud;
  for (int r = 0; r < in.height; ++r)
    for (int c = 0; c < in.width; ++c) {
      const uint16_t d = image.at(r, c);
      if (d == 0) continue;
      const Vec3 p = Deproject(in, c, r, d * in.depth_scale);
      cloud.push_back(p);
      px.push_back({p, 0, 0, 0, r, c, 0});
    }

  // 2. The table plane and its frame: z = the normal (up), x = the base x axis projected.
  const Vec3 up = camera_from_base.ApplyLinear({0, 0, 1});
  PACKTREE_ASSIGN_OR_RETURN(const Plane plane, FitPlane(cloud, up, options));
  const Vec3 n = plane.normal;
  const Vec3 bx = camera_from_base.ApplyLinear({1, 0, 0});
  Vec3 xa = bx - Dot(bx, n) * n;
  if (Norm(xa) < 1e-6) xa = Cross(n, Vec3{0, 1, 0});  // the base x axis is the normal: any x
  xa = Normalized(xa);
  const Vec3 ya = Cross(n, xa);
  const Vec3 origin = -plane.offset * n;  // the plane's point nearest the camera
  for (PixelPoint& p : px) {
    const Vec3 d = p.camera - origin;
    p.x = Dot(xa, d) * 1e3;
    p.y = Dot(ya, d) * 1e3;
    p.h = plane.Height(p.camera) * 1e3;
  }

  // 3. The top-view height map. Its cell is at least 1.5 pixel spacings on the plane, so a top
  // face has no empty cells between its points.
  HeightMap map;
  map.cell = std::max(options.cell_mm, 1.5 * plane.offset * 1e3 / std::min(in.fx, in.fy));
  double x1 = -1e300, y1 = -1e300;
  map.x0 = map.y0 = 1e300;
  for (const PixelPoint& p : px) {
    map.x0 = std::min(map.x0, p.x);
    map.y0 = std::min(map.y0, p.y);
    x1 = std::max(x1, p.x);
    y1 = std::max(y1, p.y);
  }
  map.nx = static_cast<int>((x1 - map.x0) / map.cell) + 1;
  map.ny = static_cast<int>((y1 - map.y0) / map.cell) + 1;
  if (static_cast<double>(map.nx) * map.ny > 16e6)
    return FailedPrecondition("the view covers more than 16M height-map cells of " + Mm(map.cell) +
                              " (camera too far from the plane?)");
  map.top.assign(static_cast<size_t>(map.nx) * map.ny, std::nan(""));
  for (PixelPoint& p : px) p.cell = map.Index(p.x, p.y);
  // The points of each cell: cell c holds by_cell[first[c] .. first[c + 1]).
  std::vector<int> first(map.top.size() + 1, 0), by_cell(px.size());
  for (const PixelPoint& p : px) ++first[p.cell + 1];
  for (size_t c = 0; c < map.top.size(); ++c) first[c + 1] += first[c];
  {
    std::vector<int> fill(first.begin(), first.end() - 1);
    for (size_t i = 0; i < px.size(); ++i) by_cell[fill[px[i].cell]++] = static_cast<int>(i);
  }
  // Each cell's median height: flying pixels (depths between the two sides of an edge) spread
  // over many cells but are a minority in each, where they would set a maximum.
  std::vector<double> cell_heights;
  for (size_t c = 0; c < map.top.size(); ++c) {
    if (first[c] == first[c + 1]) continue;
    cell_heights.clear();
    for (int i = first[c]; i < first[c + 1]; ++i) cell_heights.push_back(px[by_cell[i]].h);
    map.top[c] = Median(cell_heights);
  }

  // 4. Top faces: 8-connected cells above min_height whose heights differ by at most the level
  // tolerance.
  std::vector<int> label(map.top.size(), -1);
  std::vector<std::vector<int>> comps;
  for (size_t s = 0; s < map.top.size(); ++s) {
    if (label[s] >= 0 || !(map.top[s] > options.min_height_mm)) continue;
    std::vector<int> comp{static_cast<int>(s)};
    label[s] = static_cast<int>(comps.size());
    for (size_t q = 0; q < comp.size(); ++q) {
      const int c = comp[q], ix = c / map.ny, iy = c % map.ny;
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= map.nx || jy >= map.ny) continue;
          const int j = jx * map.ny + jy;
          if (label[j] >= 0 || !(map.top[j] > options.min_height_mm)) continue;
          if (std::abs(map.top[j] - map.top[c]) > options.level_tolerance_mm) continue;
          label[j] = label[s];
          comp.push_back(j);
        }
    }
    comps.push_back(std::move(comp));
  }
  // The heights of a cell's points within the level tolerance of `level` (its surface's points,
  // not the side faces'): their median is unbiased where the cell's maximum is not.
  auto surface_heights = [&](int cell, double level, std::vector<double>* out) {
    for (int i = first[cell]; i < first[cell + 1]; ++i)
      if (std::abs(px[by_cell[i]].h - level) <= options.level_tolerance_mm)
        out->push_back(px[by_cell[i]].h);
  };

  // 5. Each face: its level, rectangle and whether it is cut by the image border.
  std::vector<Face> faces;
  std::vector<int> face_of_comp(comps.size(), -1);
  for (size_t k = 0; k < comps.size(); ++k) {
    if (comps[k].size() * map.cell * map.cell < options.min_face_mm2) continue;
    std::vector<double> tops;
    for (int c : comps[k]) tops.push_back(map.top[c]);
    const double coarse = Median(tops);
    std::vector<cv::Point2f> xy;
    std::vector<double> face_heights;
    Face f;
    // The face's points: those at its level in its cells and their neighbours (a boundary
    // cell whose median is a side face's still holds the face's edge points).
    for (int c : Ring(map, comps[k], 0, 1))
      for (int i = first[c]; i < first[c + 1]; ++i) {
        const PixelPoint& p = px[by_cell[i]];
        if (std::abs(p.h - coarse) > options.level_tolerance_mm) continue;  // side-face points
        xy.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
        face_heights.push_back(p.h);
        if (p.row < options.border_margin_px || p.col < options.border_margin_px ||
            p.row >= in.height - options.border_margin_px ||
            p.col >= in.width - options.border_margin_px)
          f.cut = true;
      }
    if (xy.size() < 3) continue;
    f.comp = static_cast<int>(k);
    f.level = Median(face_heights);
    f.rect = cv::minAreaRect(xy);
    Segment& s = f.segment;
    s.top_mm = f.level;
    s.cells = static_cast<int>(comps[k].size());
    NormalizeRect(f.rect.size.width, f.rect.size.height, f.rect.angle, &f.length, &f.width,
                  &s.yaw_deg);
    s.fill = s.cells * map.cell * map.cell / std::max(1e-9, f.length * f.width);
    // The rectangle's corners at the top level must project inside the image too.
    cv::Point2f corners[4];
    f.rect.points(corners);
    for (const cv::Point2f& q : corners) {
      const Vec3 pc = origin + (q.x * 1e-3) * xa + (q.y * 1e-3) * ya + (f.level * 1e-3) * n;
      double u = -1, v = -1;
      if (pc.z > 0) Project(in, pc, &u, &v);
      if (pc.z <= 0 || u < options.border_margin_px || v < options.border_margin_px ||
          u > in.width - 1 - options.border_margin_px ||
          v > in.height - 1 - options.border_margin_px)
        f.cut = true;
    }
    face_of_comp[k] = static_cast<int>(faces.size());
    faces.push_back(std::move(f));
  }

  // 6. What each face stands on and what is beside it: the cells ~3..8 mm away are higher
  // faces, the plane, or lower faces. Cells beside exactly one side of the rectangle (not off a
  // corner) say what that side borders: a box stacked on another has the lower box's top beside
  // two or more of its sides, a box touching a lower box beside one. A lower face beside one
  // side only that is too narrow to be a box itself is ambiguous (stacked, with the other sides
  // hidden, or a box mostly hidden behind this one): reported, not guessed.
  const int r1 = static_cast<int>(std::ceil(3.0 / map.cell));
  const int r2 = r1 + std::max(1, static_cast<int>(std::ceil(4.0 / map.cell)));
  const double narrowest = options.min_units * options.grid_mm - options.snap_tolerance_mm;
  for (Face& f : faces) {
    Segment& s = f.segment;
    const double level = f.level;
    const double yaw_rad = s.yaw_deg * M_PI / 180, cos_yaw = std::cos(yaw_rad),
                 sin_yaw = std::sin(yaw_rad);
    int higher = 0, ring_total = 0;
    int side_lower[4] = {0, 0, 0, 0}, side_total[4] = {0, 0, 0, 0};
    bool side_narrow[4] = {false, false, false, false};
    std::vector<int> lower;  // cells on a lower box's top
    for (int c : Ring(map, comps[f.comp], r1, r2)) {
      const double t = map.top[c];
      if (std::isnan(t) || label[c] == f.comp) continue;
      ++ring_total;
      // Only cells of another face count as a box beside this one: flying pixels at the edges
      // leave cells of scattered heights that belong to no face.
      const int other = label[c] >= 0 ? face_of_comp[label[c]] : -1;
      if (other >= 0 && t > level + options.level_tolerance_mm) ++higher;
      const bool is_lower = other >= 0 && t < level - options.level_tolerance_mm;
      if (is_lower) lower.push_back(c);
      const double dx = map.x0 + (c / map.ny + 0.5) * map.cell - f.rect.center.x;
      const double dy = map.y0 + (c % map.ny + 0.5) * map.cell - f.rect.center.y;
      const double u = dx * cos_yaw + dy * sin_yaw, v = -dx * sin_yaw + dy * cos_yaw;
      const bool out_u = std::abs(u) > 0.5 * f.length, out_v = std::abs(v) > 0.5 * f.width;
      if (out_u == out_v) continue;  // off a corner
      const int side = out_u ? (u > 0 ? 0 : 1) : (v > 0 ? 2 : 3);
      ++side_total[side];
      side_lower[side] += is_lower;
      if (is_lower && faces[other].width < narrowest) side_narrow[side] = true;
    }
    f.higher_neighbour = higher > 0.05 * std::max(1, ring_total);
    int lower_sides = 0, last_side = 0;
    for (int side = 0; side < 4; ++side)
      if (side_lower[side] >= 3 && 2 * side_lower[side] >= side_total[side]) {
        ++lower_sides;
        last_side = side;
      }
    f.stacked = lower_sides >= 2;
    if (lower_sides == 1 && side_narrow[last_side])
      f.ambiguity =
          "ambiguous support: a lower face narrower than " + Mm(narrowest) +
          " beside one side only (stacked on a box whose other sides are hidden, or standing "
          "beside a hidden box)";
    if (f.stacked) {
      std::vector<double> support;
      for (int c : lower) surface_heights(c, map.top[c], &support);
      s.support_mm = Median(support);
    }
    s.length_mm = f.length + options.bias_length_mm;
    s.width_mm = f.width + options.bias_width_mm;
    s.height_mm = level - s.support_mm + options.bias_height_mm;
    s.top_centre_camera =
        origin + (f.rect.center.x * 1e-3) * xa + (f.rect.center.y * 1e-3) * ya + (level * 1e-3) * n;
    f.top_centre_base = base_from_camera.Apply(s.top_centre_camera);
    f.reachable = options.pick_region.Contains(f.top_centre_base);
    if (f.cut)
      s.rejected = "cut by the image border";
    else if (f.higher_neighbour)
      s.rejected = "next to a higher face (occluded)";
    else if (s.fill < options.min_fill)
      s.rejected = "not a full rectangle (fill " + std::to_string(s.fill).substr(0, 4) +
                   "): partly hidden or several boxes";
    else if (!f.reachable)
      s.rejected = "outside the pick region";
  }
  if (faces.empty()) return NotFound(kEmptyPickArea);

  // 7. Choose: the highest eligible face (ties: the first found, i.e. deterministic).
  MeasuredBox out;
  out.plane = plane;
  for (size_t k = 0; k < faces.size(); ++k)
    if (faces[k].segment.rejected.empty() &&
        (out.chosen < 0 || faces[k].segment.top_mm > faces[out.chosen].segment.top_mm))
      out.chosen = static_cast<int>(k);
  for (const Face& f : faces) out.segments.push_back(f.segment);
  if (out.chosen < 0) {
    std::string why = "no box to pick: ";
    for (size_t k = 0; k < faces.size(); ++k) {
      const Vec3 b = faces[k].top_centre_base;
      char at[96];
      std::snprintf(at, sizeof at, "%sface at %.0f mm (base %.3f, %.3f, %.3f) ", k ? "; " : "",
                    faces[k].segment.top_mm, b.x, b.y, b.z);
      why += at + faces[k].segment.rejected;
    }
    return NotFound(why);
  }
  for (size_t k = 0; k < out.segments.size(); ++k)
    if (static_cast<int>(k) != out.chosen && out.segments[k].rejected.empty())
      out.segments[k].rejected = "lower than the chosen face";

  // 8. Measure the chosen face: snap every side; any that does not snap makes it unmeasurable.
  const Face& f = faces[out.chosen];
  const Segment& s = f.segment;
  out.length_mm = s.length_mm;
  out.width_mm = s.width_mm;
  out.height_mm = s.height_mm;
  out.stacked = f.stacked;
  const Snap sl = SnapToGrid(s.length_mm, "length", options);
  const Snap sw = SnapToGrid(s.width_mm, "width", options);
  const Snap sh = SnapToGrid(s.height_mm, "height", options);
  out.measurable =
      sl.reason.empty() && sw.reason.empty() && sh.reason.empty() && f.ambiguity.empty();
  out.reason = f.ambiguity;
  for (const Snap* snap : {&sl, &sw, &sh})
    if (!snap->reason.empty()) out.reason += (out.reason.empty() ? "" : "; ") + snap->reason;
  if (out.measurable) {
    out.length_units = sl.units;
    out.width_units = sw.units;
    out.height_units = sh.units;
  }

  // 9. The grasp in the base frame.
  const double yaw = s.yaw_deg * M_PI / 180.0;
  const Vec3 along_camera = std::cos(yaw) * xa + std::sin(yaw) * ya;
  const Vec3 up_base = Normalized(base_from_camera.ApplyLinear(n));
  Vec3 along_base = base_from_camera.ApplyLinear(along_camera);
  along_base = Normalized(along_base - Dot(along_base, up_base) * up_base);
  double yaw_base = std::atan2(along_base.y, along_base.x) * 180.0 / M_PI;
  yaw_base = std::fmod(yaw_base + 360.0, 180.0);
  out.grasp_position_base = f.top_centre_base;
  out.grasp_yaw_deg = yaw_base;
  const Vec3 side_base = Cross(up_base, along_base);
  out.base_from_top.r = {along_base.x, side_base.x,  up_base.x,   along_base.y, side_base.y,
                         up_base.y,    along_base.z, side_base.z, up_base.z};
  out.base_from_top.t = f.top_centre_base;
  return out;
}

StatusOr<ContainerCheck> CheckContainer(const DepthImage& image, const CaptureContext& capture,
                                        const Transform& base_from_container,
                                        const std::vector<int32_t>& expected_units,
                                        const ContainerCheckOptions& options) {
  const Intrinsics& in = image.intrinsics;
  PACKTREE_RETURN_IF_ERROR(ValidateIntrinsics(in, "container image intrinsics"));
  const int nx = options.cells_x, ny = options.cells_y;
  if (nx <= 0 || ny <= 0)
    return InvalidArgument("container check: cells_x and cells_y must be > 0");
  if (expected_units.size() != static_cast<size_t>(nx) * ny)
    return InvalidArgument("container check: the expected height map has " +
                           std::to_string(expected_units.size()) + " cells, the container " +
                           std::to_string(nx) + "x" + std::to_string(ny));
  if (image.depth.size() != static_cast<size_t>(in.width) * in.height)
    return InvalidArgument("container check: the image size does not match its intrinsics");
  const Transform container_from_camera = base_from_container.Inverse() * capture.BaseFromCamera();
  const double g = options.grid_mm * 1e-3, half_inner = 0.5 * options.cell_inner_fraction;
  std::vector<std::vector<double>> heights(static_cast<size_t>(nx) * ny);
  const double edge_units = options.edge_mm * 1e-3 / in.depth_scale;
  const auto on_edge = [&](int r, int c, uint16_t d) {
    if (options.edge_mm <= 0) return false;
    static constexpr int kDr[4] = {-1, 1, 0, 0}, kDc[4] = {0, 0, -1, 1};
    for (int k = 0; k < 4; ++k) {
      const int rr = r + kDr[k], cc = c + kDc[k];
      if (rr < 0 || cc < 0 || rr >= in.height || cc >= in.width) return true;
      const uint16_t n = image.at(rr, cc);
      if (n == 0 || std::abs(static_cast<double>(n) - d) > edge_units) return true;
    }
    return false;
  };
  for (int r = 0; r < in.height; ++r)
    for (int c = 0; c < in.width; ++c) {
      const uint16_t d = image.at(r, c);
      if (d == 0 || on_edge(r, c, d)) continue;
      const Vec3 q = container_from_camera.Apply(Deproject(in, c, r, d * in.depth_scale));
      const double fx = q.x / g, fy = q.y / g;
      if (fx < 0 || fy < 0 || fx >= nx || fy >= ny) continue;
      const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
      if (std::abs(fx - ix - 0.5) > half_inner || std::abs(fy - iy - 0.5) > half_inner) continue;
      heights[static_cast<size_t>(ix) * ny + iy].push_back(q.z * 1e3 - options.floor_offset_mm);
    }
  ContainerCheck out;
  out.measured_mm.assign(heights.size(), std::nan(""));
  std::string cells;
  for (size_t i = 0; i < heights.size(); ++i) {
    if (static_cast<int>(heights[i].size()) < options.min_points) {
      ++out.unobserved;
      continue;
    }
    out.measured_mm[i] = Median(heights[i]);
    const double expected = expected_units[i] * options.grid_mm;
    if (std::abs(out.measured_mm[i] - expected) > options.tolerance_mm) {
      out.differing.push_back(static_cast<int>(i));
      char buf[96];
      std::snprintf(buf, sizeof buf, "%s(%zu,%zu) measured %.0f mm, expected %.0f mm",
                    cells.empty() ? "" : "; ", i / ny, i % ny,
                    std::round(out.measured_mm[i]) + 0.0,  // + 0.0: no "-0"
                    expected);
      cells += buf;
    }
  }
  out.ok = out.differing.empty();
  char head[128];
  std::snprintf(head, sizeof head, "container check: %zu of %zu cells differ beyond %.0f mm",
                out.differing.size(), heights.size(), options.tolerance_mm);
  out.message =
      out.ok ? "container check: ok (" + std::to_string(out.unobserved) + " cells unobserved)"
             : std::string(head) + ": " + cells;
  return out;
}

}  // namespace packtree::deploy::vision
