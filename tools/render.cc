#include "tools/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

namespace packtree::render {

namespace {

constexpr double kCos30 = 0.86602540378443864676;
constexpr double kMargin = 0.9;  // share of the drawing area the bin may use

cv::Vec3b Shade(const cv::Vec3b& c, double f) {
  return {static_cast<uint8_t>(std::lround(c[0] * f)), static_cast<uint8_t>(std::lround(c[1] * f)),
          static_cast<uint8_t>(std::lround(c[2] * f))};
}

cv::Scalar S(const cv::Vec3b& c) { return {double(c[0]), double(c[1]), double(c[2])}; }

// A small blue -> green -> yellow ramp (viridis-like), t in [0, 1].
cv::Vec3b Ramp(double t) {
  static const double stops[5][3] = {// RGB
                                     {68, 1, 84},
                                     {59, 82, 139},
                                     {33, 145, 140},
                                     {94, 201, 98},
                                     {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  double rgb[3];
  for (int k = 0; k < 3; ++k) rgb[k] = stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f;
  return {static_cast<uint8_t>(std::lround(rgb[2])), static_cast<uint8_t>(std::lround(rgb[1])),
          static_cast<uint8_t>(std::lround(rgb[0]))};
}

void FillPoly(cv::Mat& img, const PanelLayout& lay, const double (*p)[3], const cv::Vec3b& c) {
  cv::Point pts[4];
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d q = lay.Iso(p[k][0], p[k][1], p[k][2]);
    pts[k] = cv::Point(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
  }
  cv::fillConvexPoly(img, pts, 4, S(c), cv::LINE_8);
  for (int k = 0; k < 4; ++k) cv::line(img, pts[k], pts[(k + 1) % 4], S(Shade(c, 0.45)), 1);
}

void Line(cv::Mat& img, const PanelLayout& lay, double x1, double y1, double z1, double x2,
          double y2, double z2, const cv::Scalar& c) {
  const cv::Point2d a = lay.Iso(x1, y1, z1), b = lay.Iso(x2, y2, z2);
  cv::line(img, cv::Point(int(std::lround(a.x)), int(std::lround(a.y))),
           cv::Point(int(std::lround(b.x)), int(std::lround(b.y))), c, 1, cv::LINE_AA);
}

// Painter's order for the isometric view: a box is drawn after every box it hides, i.e. every box
// lying entirely on the smaller side of it along some axis (and not on its larger side along
// another axis: such pairs never overlap on screen). Ties and cycles fall back to the smallest
// x + y + z of the near corner.
std::vector<int> PaintOrder(const std::vector<Box3>& b) {
  const int n = static_cast<int>(b.size());
  auto below = [](const Box3& a, const Box3& c) {  // a behind c
    return a.x2() <= c.x || a.y2() <= c.y || a.z2() <= c.z;
  };
  std::vector<int> order;
  std::vector<uint8_t> done(n, 0);
  for (int step = 0; step < n; ++step) {
    int pick = -1;
    for (int i = 0; i < n && pick < 0; ++i) {
      if (done[i]) continue;
      bool free = true;
      for (int j = 0; j < n && free; ++j)
        if (!done[j] && j != i && below(b[j], b[i]) && !below(b[i], b[j])) free = false;
      if (free) pick = i;
    }
    if (pick < 0) {
      int64_t best = INT64_MAX;
      for (int i = 0; i < n; ++i)
        if (!done[i] && int64_t{b[i].x2()} + b[i].y2() + b[i].z2() < best)
          best = int64_t{b[i].x2()} + b[i].y2() + b[i].z2(), pick = i;
    }
    done[pick] = 1;
    order.push_back(pick);
  }
  return order;
}

// The isometric bin's floor and back edges (drawn before the boxes) and front edges (after).
const cv::Scalar kWallColor(170, 170, 170);
void DrawBinBack(cv::Mat& img, const PanelLayout& lay) {
  const double L = lay.bin().l, W = lay.bin().w, H = lay.bin().h;
  const double floor[4][3] = {{0, 0, 0}, {L, 0, 0}, {L, W, 0}, {0, W, 0}};
  cv::Point pts[4];
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d q = lay.Iso(floor[k][0], floor[k][1], floor[k][2]);
    pts[k] = cv::Point(int(std::lround(q.x)), int(std::lround(q.y)));
  }
  cv::fillConvexPoly(img, pts, 4, S(kFloorColor));
  Line(img, lay, 0, 0, 0, 0, 0, H, kWallColor);
  Line(img, lay, L, 0, 0, L, 0, H, kWallColor);
  Line(img, lay, 0, W, 0, 0, W, H, kWallColor);
  Line(img, lay, 0, 0, H, L, 0, H, kWallColor);
  Line(img, lay, 0, 0, H, 0, W, H, kWallColor);
}
void DrawBinFront(cv::Mat& img, const PanelLayout& lay) {
  const double L = lay.bin().l, W = lay.bin().w, H = lay.bin().h;
  Line(img, lay, L, W, 0, L, W, H, kWallColor);
  Line(img, lay, L, 0, H, L, W, H, kWallColor);
  Line(img, lay, 0, W, H, L, W, H, kWallColor);
}

}  // namespace

PanelLayout::PanelLayout(const Size3& bin) : bin_(bin) {
  const double L = bin.l, W = bin.w, H = bin.h;
  const double area_w = kIsoWidth, area_h = kPanelHeight - kCaptionHeight - 20;
  // Screen extent: u in [-W cos30, L cos30] * s, v in [-H, (L + W) / 2] * s.
  iso_scale_ = kMargin * std::min(area_w / ((L + W) * kCos30), area_h / (H + (L + W) / 2));
  const double u_min = -W * kCos30 * iso_scale_, u_max = L * kCos30 * iso_scale_;
  const double v_min = -H * iso_scale_, v_max = (L + W) / 2 * iso_scale_;
  iso_x0_ = 10 + (area_w - (u_max - u_min)) / 2 - u_min;
  iso_y0_ = 10 + (area_h - (v_max - v_min)) / 2 - v_min;
  top_scale_ = kTopSize / std::max(L, W);
  top_x0_ = kTopLeft + (kTopSize - L * top_scale_) / 2;
  top_y0_ = kTopTop + (kTopSize - W * top_scale_) / 2 + W * top_scale_;  // y grows upward
}

cv::Point2d PanelLayout::Iso(double x, double y, double z) const {
  return {iso_x0_ + (x - y) * kCos30 * iso_scale_, iso_y0_ + ((x + y) / 2 - z) * iso_scale_};
}

cv::Point2d PanelLayout::Top(double x, double y) const {
  return {top_x0_ + x * top_scale_, top_y0_ - y * top_scale_};
}

cv::Vec3b ArrivalColor(int32_t index, int32_t count) {
  return Ramp(count <= 1 ? 0.0 : static_cast<double>(index) / (count - 1));
}

cv::Vec3b HeightColor(int32_t height, int32_t bin_height) {
  if (height <= 0) return {250, 250, 250};
  const double t = static_cast<double>(height) / std::max(1, bin_height);
  const uint8_t g = static_cast<uint8_t>(std::lround(225 - 190 * std::clamp(t, 0.0, 1.0)));
  return {g, g, g};  // the taller, the darker
}

std::string EpisodeCaption(int64_t seq, const Size3& bin, const std::vector<Box3>& placements) {
  int64_t volume = 0;
  for (const Box3& b : placements) volume += b.Volume();
  char buf[160];
  std::snprintf(buf, sizeof buf, "seq %lld: %zu items, utilization %.1f%%",
                static_cast<long long>(seq), placements.size(),
                100.0 * static_cast<double>(volume) / static_cast<double>(bin.Volume()));
  return buf;
}

cv::Mat RenderEpisode(const Size3& bin, const std::vector<Box3>& placements,
                      const std::string& caption) {
  cv::Mat img(kPanelHeight, kPanelWidth, CV_8UC3, S(kBackground));
  const PanelLayout lay(bin);
  const double L = bin.l, W = bin.w;

  // Isometric view: floor, back edges, boxes far to near, front edges.
  DrawBinBack(img, lay);
  const int32_t n = static_cast<int32_t>(placements.size());
  for (int i : PaintOrder(placements)) {
    const Box3& b = placements[i];
    const double x1 = b.x, y1 = b.y, z1 = b.z, x2 = b.x2(), y2 = b.y2(), z2 = b.z2();
    const cv::Vec3b c = ArrivalColor(i, n);
    const double top[4][3] = {{x1, y1, z2}, {x2, y1, z2}, {x2, y2, z2}, {x1, y2, z2}};
    const double side_x[4][3] = {{x2, y1, z1}, {x2, y2, z1}, {x2, y2, z2}, {x2, y1, z2}};
    const double side_y[4][3] = {{x1, y2, z1}, {x2, y2, z1}, {x2, y2, z2}, {x1, y2, z2}};
    FillPoly(img, lay, side_x, Shade(c, 0.8));
    FillPoly(img, lay, side_y, Shade(c, 0.62));
    FillPoly(img, lay, top, c);
  }
  DrawBinFront(img, lay);

  // Top view of the height map: boxes painted in order of their top, so each pixel shows the
  // highest top above it.
  {
    const cv::Point2d a = lay.Top(0, W), b = lay.Top(L, 0);
    cv::rectangle(img, cv::Point(int(std::lround(a.x)), int(std::lround(a.y))),
                  cv::Point(int(std::lround(b.x)) - 1, int(std::lround(b.y)) - 1),
                  S(HeightColor(0, bin.h)), cv::FILLED);
    std::vector<int> by_top(n);
    for (int i = 0; i < n; ++i) by_top[i] = i;
    std::stable_sort(by_top.begin(), by_top.end(),
                     [&](int p, int q) { return placements[p].z2() < placements[q].z2(); });
    for (int i : by_top) {
      const Box3& bx = placements[i];
      const cv::Point2d p = lay.Top(bx.x, bx.y2()), q = lay.Top(bx.x2(), bx.y);
      const cv::Point p1(int(std::lround(p.x)), int(std::lround(p.y)));
      const cv::Point p2(int(std::lround(q.x)) - 1, int(std::lround(q.y)) - 1);
      cv::rectangle(img, p1, p2, S(HeightColor(bx.z2(), bin.h)), cv::FILLED);
      cv::rectangle(img, p1, p2, cv::Scalar(90, 90, 90), 1);
    }
    cv::rectangle(img, cv::Point(int(std::lround(a.x)) - 1, int(std::lround(a.y)) - 1),
                  cv::Point(int(std::lround(b.x)), int(std::lround(b.y))), cv::Scalar(60, 60, 60),
                  1);
    cv::putText(img, "height map (top view)", cv::Point(kTopLeft, kTopTop - 12),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  cv::putText(img, caption, cv::Point(12, kPanelHeight - 14), cv::FONT_HERSHEY_SIMPLEX, 0.6,
              cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  return img;
}

cv::Mat RenderDecision(const Size3& bin, const std::vector<Box3>& placements,
                       const std::vector<Leaf>& leaves, const std::string& caption) {
  cv::Mat img = RenderEpisode(bin, placements, caption);
  const PanelLayout lay(bin);
  const auto px = [](const cv::Point2d& p) {
    return cv::Point(int(std::lround(p.x)), int(std::lround(p.y)));
  };
  // Footprints: the scheme's first, the proposals over them, the chosen one last and filled.
  for (int pass = 0; pass < 3; ++pass)
    for (const Leaf& leaf : leaves) {
      if ((pass == 2) != leaf.chosen || (pass == 1) != (leaf.proposal && !leaf.chosen)) continue;
      const Box3& b = leaf.box;
      const cv::Point p1 = px(lay.Top(b.x, b.y2())), q = px(lay.Top(b.x2(), b.y));
      const cv::Point p2(q.x - 1, q.y - 1);
      if (leaf.chosen) {
        cv::rectangle(img, p1, p2, S(kChosenLeafColor), cv::FILLED);
      } else {
        cv::rectangle(img, p1, p2, S(leaf.proposal ? kProposalLeafColor : kSchemeLeafColor), 2);
      }
    }
  for (const Leaf& leaf : leaves) {
    if (!leaf.chosen) continue;
    const Box3& b = leaf.box;
    const double xs[2] = {double(b.x), double(b.x2())}, ys[2] = {double(b.y), double(b.y2())},
                 zs[2] = {double(b.z), double(b.z2())};
    for (int axis = 0; axis < 3; ++axis)  // the 12 edges: 4 along each axis
      for (int u = 0; u < 2; ++u)
        for (int v = 0; v < 2; ++v) {
          double a[3], e[3];
          const int i = (axis + 1) % 3, j = (axis + 2) % 3;
          const double* c[3] = {xs, ys, zs};
          a[axis] = c[axis][0];
          e[axis] = c[axis][1];
          a[i] = e[i] = c[i][u];
          a[j] = e[j] = c[j][v];
          cv::line(img, px(lay.Iso(a[0], a[1], a[2])), px(lay.Iso(e[0], e[1], e[2])),
                   S(kChosenLeafColor), 2, cv::LINE_AA);
        }
  }
  int proposals = 0;
  for (const Leaf& leaf : leaves) proposals += leaf.proposal;
  const std::string legend = "blue: " + std::to_string(leaves.size() - proposals) +
                             " scheme leaves, orange: " + std::to_string(proposals) +
                             " proposals, green: chosen";
  cv::putText(img, legend, cv::Point(kPanelWidth - 475, kTopTop + kTopSize + 40),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  return img;
}

cv::Mat RenderPosed(const Size3& bin, const std::vector<PosedBox>& boxes,
                    const std::string& caption) {
  cv::Mat img(kPanelHeight, kPanelWidth, CV_8UC3, S(kBackground));
  const PanelLayout lay(bin);
  DrawBinBack(img, lay);
  const int32_t n = static_cast<int32_t>(boxes.size());
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  // The viewer looks from +x, +y, +z: the smaller x + y + z of the centre, the farther.
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return boxes[a].cx + boxes[a].cy + boxes[a].cz < boxes[b].cx + boxes[b].cy + boxes[b].cz;
  });
  int moved = 0;
  for (int i : order) {
    const PosedBox& b = boxes[i];
    moved += b.moved;
    // Rotation matrix of the unit quaternion.
    const double x = b.qx, y = b.qy, z = b.qz, w = b.qw;
    const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
    const double half[3] = {b.size.l / 2.0, b.size.w / 2.0, b.size.h / 2.0};
    auto corner = [&](int sx, int sy, int sz, double* out) {
      const double local[3] = {sx * half[0], sy * half[1], sz * half[2]};
      const double centre[3] = {b.cx, b.cy, b.cz};
      for (int k = 0; k < 3; ++k)
        out[k] = centre[k] + r[k][0] * local[0] + r[k][1] * local[1] + r[k][2] * local[2];
    };
    const cv::Vec3b c = b.moved ? cv::Vec3b(40, 40, 220) : ArrivalColor(i, n);
    // The six faces: axis, sign; a face is visible when its normal points toward the viewer.
    for (int axis = 0; axis < 3; ++axis) {
      for (int sign : {-1, 1}) {
        const double facing = sign * (r[0][axis] + r[1][axis] + r[2][axis]);
        if (facing <= 0) continue;
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        const int su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
        double p[4][3];
        for (int k = 0; k < 4; ++k) {
          int s3[3];
          s3[axis] = sign;
          s3[u] = su[k];
          s3[v] = sv[k];
          corner(s3[0], s3[1], s3[2], p[k]);
        }
        const double shade = axis == 2 ? 1.0 : axis == 0 ? 0.8 : 0.62;
        FillPoly(img, lay, p, Shade(c, shade));
      }
    }
  }
  DrawBinFront(img, lay);
  char line[96];
  std::snprintf(line, sizeof line, "moved: %d of %d (red)", moved, n);
  cv::putText(img, line, cv::Point(kTopLeft, kTopTop - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  int row = 0;
  for (int i = 0; i < n && row < 12; ++i) {
    if (!boxes[i].moved) continue;
    std::snprintf(line, sizeof line, "idx %d", i);
    cv::putText(img, line, cv::Point(kTopLeft, kTopTop + 14 + 20 * row++), cv::FONT_HERSHEY_SIMPLEX,
                0.5, cv::Scalar(40, 40, 220), 1, cv::LINE_AA);
  }
  cv::putText(img, caption, cv::Point(12, kPanelHeight - 14), cv::FONT_HERSHEY_SIMPLEX, 0.6,
              cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  return img;
}

cv::Mat RenderSheet(const std::vector<cv::Mat>& panels) {
  if (panels.empty()) return cv::Mat(kPanelHeight, kPanelWidth, CV_8UC3, S(kBackground));
  cv::Mat sheet;
  cv::hconcat(panels, sheet);
  return sheet;
}

}  // namespace packtree::render
