// The independent checker (see checker.h). Written from the specifications only; deliberately
// simple: box scans, voxels, integer hulls, a dense SVD for the least-squares load split.
#include "tests/core/checker.h"

// GCC's false -Wmaybe-uninitialized inside Eigen's dense solvers (clang has no such warning).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Dense>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

namespace packtree::testing {
namespace {

using Point = std::pair<int64_t, int64_t>;

constexpr int64_t kMaxVoxels = int64_t{64} * 64 * 64;

int64_t Top(const Box3& b) { return int64_t{b.z} + b.h; }

// Positive-area intersection of the footprints (x, y, l, w) of a and b.
bool FootprintInteriorsMeet(const Box3& a, const Box3& b) {
  return a.x < b.x + b.l && b.x < a.x + a.l && a.y < b.y + b.w && b.y < a.y + a.w;
}

bool VolumesMeet(const Box3& a, const Box3& b) {
  return FootprintInteriorsMeet(a, b) && a.z < b.z + b.h && b.z < a.z + a.h;
}

Box3 Intersection(const Box3& a, const Box3& b) {
  const int32_t x1 = std::max(a.x, b.x), y1 = std::max(a.y, b.y), z1 = std::max(a.z, b.z);
  const int32_t x2 = std::min(a.x + a.l, b.x + b.l), y2 = std::min(a.y + a.w, b.y + b.w);
  const int32_t z2 = std::min(a.z + a.h, b.z + b.h);
  return {x1, y1, z1, x2 - x1, y2 - y1, z2 - z1};
}

__int128 Cross(const Point& o, const Point& a, const Point& b) {
  return static_cast<__int128>(a.first - o.first) * (b.second - o.second) -
         static_cast<__int128>(a.second - o.second) * (b.first - o.first);
}

// Andrew's monotone chain; counter-clockwise, collinear points dropped.
std::vector<Point> ConvexHullOf(std::vector<Point> pts) {
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return pts;
  std::vector<Point> hull(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && Cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && Cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  hull.resize(k - 1);
  return hull;
}

std::string HullString(const std::vector<Point>& hull) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < hull.size(); ++i)
    os << (i ? " " : "") << "(" << hull[i].first << "," << hull[i].second << ")";
  os << "]";
  return os.str();
}

std::string ContactsString(const std::vector<int32_t>& supporters, const std::vector<Box3>& c) {
  std::ostringstream os;
  os << "{";
  for (size_t i = 0; i < c.size(); ++i) {
    os << (i ? ", " : "") << "box " << supporters[i] << ": [" << c[i].x << "," << c[i].x + c[i].l
       << ")x[" << c[i].y << "," << c[i].y + c[i].w << ")";
  }
  os << "}";
  return os.str();
}

std::string Fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string Percent(int64_t num, int64_t den) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%lld/%lld = %.2f%%", static_cast<long long>(num),
                static_cast<long long>(den), 100.0 * static_cast<double>(num) / den);
  return buf;
}

// ---- pct-massflow passes -----------------------------------------------------------------------

struct PileView {
  const std::vector<PileBox>* pile;
  const PileBox* extra;  // index pile->size() when not null
  int32_t size() const { return static_cast<int32_t>(pile->size()) + (extra ? 1 : 0); }
  const PileBox& operator[](int32_t i) const {
    return i < static_cast<int32_t>(pile->size()) ? (*pile)[i] : *extra;
  }
};

struct PassResult {
  std::vector<Verdict> verdict;
  std::vector<double> mass, com_x, com_y, margin;
  std::vector<uint8_t> loaded, hull_near;
  bool any_near = false;
};

// One top-down pass. snap: values within `tol` of a boundary are taken as on it (not strictly
// inside, least-squares m = 0); otherwise plain double comparisons.
PassResult RunPass(const PileView& pile, const std::vector<int32_t>& order, double tol, bool snap) {
  const int32_t n = pile.size();
  PassResult r;
  r.verdict.assign(n, Verdict::kPass);
  r.mass.resize(n);
  r.com_x.resize(n);
  r.com_y.resize(n);
  r.margin.assign(n, 0.0);
  r.loaded.assign(n, 0);
  r.hull_near.assign(n, 0);
  std::vector<double> mx(n), my(n);
  for (int32_t i = 0; i < n; ++i) {
    const Box3& b = pile[i].box;
    r.mass[i] = pile[i].mass;
    mx[i] = pile[i].mass * (b.x + 0.5 * b.l);
    my[i] = pile[i].mass * (b.y + 0.5 * b.w);
  }
  auto add_load = [&](int32_t s, double m, double px, double py) {
    r.mass[s] += m;
    mx[s] += m * px;
    my[s] += m * py;
    if (m != 0.0) r.loaded[s] = 1;
  };
  for (int32_t i : order) {
    const PileBox& p = pile[i];
    const Box3& b = p.box;
    const bool exact = !r.loaded[i];
    const int64_t px2 = 2 * int64_t{b.x} + b.l, py2 = 2 * int64_t{b.y} + b.w;
    double cx = 0.5 * px2, cy = 0.5 * py2;
    if (!exact && r.mass[i] != 0.0) {
      cx = mx[i] / r.mass[i];
      cy = my[i] / r.mass[i];
    }
    r.com_x[i] = cx;
    r.com_y[i] = cy;
    if (b.z == 0) continue;  // the floor carries anything
    // core/stability.h: a stack whose mass cancels to within 1e-9 of the box's own mass has no
    // centre of mass and is unstable.
    if (!exact && std::fabs(r.mass[i]) <= 1e-9 * p.mass) {
      r.verdict[i] = Verdict::kFail;
      r.margin[i] = -std::numeric_limits<double>::infinity();
      continue;
    }
    const int32_t ns = static_cast<int32_t>(p.contacts.size());
    if (ns == 0) {
      r.verdict[i] = Verdict::kFail;
      r.margin[i] = -std::numeric_limits<double>::infinity();
      continue;
    }
    r.margin[i] = ShrunkHullMargin(p.contacts, cx, cy);
    if (exact) {
      r.verdict[i] =
          StrictlyInsideHullExact(p.contacts, px2, py2, 1) ? Verdict::kPass : Verdict::kFail;
    } else if (std::fabs(r.margin[i]) <= tol) {
      r.hull_near[i] = 1;
      r.any_near = true;
      r.verdict[i] = (!snap && r.margin[i] > 0) ? Verdict::kPass : Verdict::kFail;
    } else {
      r.verdict[i] = r.margin[i] > 0 ? Verdict::kPass : Verdict::kFail;
    }

    // Pass the stack down.
    const double m = r.mass[i];
    int32_t direct = -1;
    for (int32_t k = 0; k < ns && direct < 0; ++k) {
      const Box3& c = p.contacts[k];
      bool inside;
      if (exact) {
        inside = 2 * int64_t{c.x} < px2 && px2 < 2 * (int64_t{c.x} + c.l) &&
                 2 * int64_t{c.y} < py2 && py2 < 2 * (int64_t{c.y} + c.w);
      } else {
        const double d =
            std::min(std::min(cx - c.x, c.x + c.l - cx), std::min(cy - c.y, c.y + c.w - cy));
        if (std::fabs(d) <= tol) {
          r.any_near = true;
          inside = !snap && d > 0;
        } else {
          inside = d > 0;
        }
      }
      if (inside) direct = k;
    }
    if (direct >= 0) {
      add_load(p.supporters[direct], m, cx, cy);
    } else if (ns == 1) {
      add_load(p.supporters[0], m, cx, cy);
    } else {
      std::vector<double> ccx(ns), ccy(ns);
      for (int32_t k = 0; k < ns; ++k) {
        ccx[k] = p.contacts[k].x + 0.5 * p.contacts[k].l;
        ccy[k] = p.contacts[k].y + 0.5 * p.contacts[k].w;
      }
      if (ns == 2) {
        const double bx = ccx[0] - ccx[1], by = ccy[0] - ccy[1];
        const double len2 = bx * bx + by * by;
        const double r0 = std::fabs((cx - ccx[1]) * bx + (cy - ccy[1]) * by) / len2;
        const double r1 = std::fabs((cx - ccx[0]) * -bx + (cy - ccy[0]) * -by) / len2;
        add_load(p.supporters[0], m * r0, ccx[0], ccy[0]);
        add_load(p.supporters[1], m * r1, ccx[1], ccy[1]);
      } else {
        const int32_t rows = ns * (ns - 1) / 2 + 1;
        Eigen::MatrixXd a = Eigen::MatrixXd::Zero(rows, ns);
        Eigen::VectorXd rhs = Eigen::VectorXd::Zero(rows);
        int32_t row = 0;
        for (int32_t s = 0; s < ns; ++s) {
          for (int32_t t = s + 1; t < ns; ++t, ++row) {
            const double bx = ccx[s] - ccx[t], by = ccy[s] - ccy[t];
            const double mol = (cx - ccx[s]) * bx + (cy - ccy[s]) * by;
            bool nonzero = mol != 0.0;
            if (std::fabs(mol) <= tol * std::sqrt(bx * bx + by * by)) {
              r.any_near = true;
              if (snap) nonzero = false;
            }
            if (nonzero) {
              a(row, s) = 1.0;
              a(row, t) = -std::fabs((cx - ccx[t]) * bx + (cy - ccy[t]) * by) / mol;
            }
          }
        }
        a.row(rows - 1).setOnes();
        rhs(rows - 1) = 1.0;
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
        svd.setThreshold(std::numeric_limits<double>::epsilon() * std::max(rows, ns));
        const Eigen::VectorXd ratio = svd.solve(rhs);
        for (int32_t k = 0; k < ns; ++k) add_load(p.supporters[k], m * ratio(k), ccx[k], ccy[k]);
      }
    }
  }
  return r;
}

PileResult EvaluatePileView(const PileView& pile, double tol) {
  const int32_t n = pile.size();
  std::vector<int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  // Top-down: a supporter's top equals the bottom of what rests on it, so its z is lower.
  std::stable_sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
    if (pile[a].box.z != pile[b].box.z) return pile[a].box.z > pile[b].box.z;
    return a > b;
  });
  PassResult snap = RunPass(pile, order, tol, /*snap=*/true);
  PileResult out;
  out.verdict = snap.verdict;
  if (snap.any_near) {
    PassResult raw = RunPass(pile, order, tol, /*snap=*/false);
    for (int32_t i = 0; i < n; ++i) {
      if (snap.hull_near[i] || raw.hull_near[i] || snap.verdict[i] != raw.verdict[i])
        out.verdict[i] = Verdict::kBorderline;
    }
  }
  out.stack_mass = std::move(snap.mass);
  out.com_x = std::move(snap.com_x);
  out.com_y = std::move(snap.com_y);
  out.margin = std::move(snap.margin);
  out.loaded = std::move(snap.loaded);
  return out;
}

}  // namespace

// ---- strings
// --------------------------------------------------------------------------------------

const char* KindName(ViolationKind kind) {
  switch (kind) {
    case ViolationKind::kSequence:
      return "sequence";
    case ViolationKind::kOrientation:
      return "orientation";
    case ViolationKind::kContainment:
      return "containment";
    case ViolationKind::kOverlap:
      return "overlap";
    case ViolationKind::kLanding:
      return "landing";
    case ViolationKind::kStability:
      return "stability";
    case ViolationKind::kPileStability:
      return "pile-stability";
    case ViolationKind::kGripper:
      return "gripper";
    case ViolationKind::kUtilization:
      return "utilization";
  }
  return "?";
}

std::string Violation::ToString() const {
  std::ostringstream os;
  if (step >= 0)
    os << "step " << step;
  else
    os << "episode";
  os << " [" << KindName(kind) << "] " << message;
  return os.str();
}

std::string StepCheck::ToString() const {
  std::ostringstream os;
  for (const auto& v : violations) os << v.ToString() << "\n";
  for (const auto& v : borderline) os << "(borderline) " << v.ToString() << "\n";
  return os.str();
}

std::string CheckReport::ToString(int max_lines) const {
  std::ostringstream os;
  os << num_placements << " placements, utilization " << Fmt(utilization) << ", "
     << violations.size() << " violations, " << borderline.size() << " borderline\n";
  int lines = 0;
  for (const auto& v : violations) {
    if (lines++ >= max_lines) break;
    os << "  " << v.ToString() << "\n";
  }
  for (const auto& v : borderline) {
    if (lines++ >= max_lines) break;
    os << "  (borderline) " << v.ToString() << "\n";
  }
  return os.str();
}

bool SchemeIsComplete(const Setting& setting) {
  return (setting.scheme == CandidateScheme::kFc && setting.fc_stride == 1) ||
         (setting.stability == StabilityRule::kNone && !setting.gripper.on() &&
          setting.scheme != CandidateScheme::kEp);
}

std::string BoxString(const Box3& b) {
  std::ostringstream os;
  os << "x=" << b.x << " y=" << b.y << " z=" << b.z << " " << b.l << "x" << b.w << "x" << b.h;
  return os.str();
}

// ---- low-level pieces
// -----------------------------------------------------------------------------

std::vector<Size3> AllowedSizes(const Size3& s, int orientation_count) {
  std::vector<Size3> out;
  auto add = [&](int32_t l, int32_t w, int32_t h) {
    const Size3 t{l, w, h};
    for (const Size3& u : out)
      if (u.l == t.l && u.w == t.w && u.h == t.h) return;
    out.push_back(t);
  };
  add(s.l, s.w, s.h);
  if (orientation_count >= 2) add(s.w, s.l, s.h);
  if (orientation_count >= 6) {
    add(s.l, s.h, s.w);
    add(s.w, s.h, s.l);
    add(s.h, s.l, s.w);
    add(s.h, s.w, s.l);
  }
  return out;
}

bool OrientationAllowed(const Size3& item, const Size3& placed, int orientation_count) {
  if (orientation_count == 1) return placed.l == item.l && placed.w == item.w && placed.h == item.h;
  if (orientation_count == 2)
    return placed.h == item.h && ((placed.l == item.l && placed.w == item.w) ||
                                  (placed.l == item.w && placed.w == item.l));
  // Any permutation: the sorted sides agree.
  int32_t a[3] = {item.l, item.w, item.h}, b[3] = {placed.l, placed.w, placed.h};
  std::sort(a, a + 3);
  std::sort(b, b + 3);
  return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

Support ComputeSupportFromBoxes(const std::vector<Box3>& boxes, int32_t count, const Box3& b) {
  Support s;
  if (b.z == 0) return s;
  const int32_t cxs[4] = {b.x, b.x + b.l - 1, b.x, b.x + b.l - 1};
  const int32_t cys[4] = {b.y, b.y, b.y + b.w - 1, b.y + b.w - 1};
  bool corner[4] = {false, false, false, false};
  for (int32_t j = 0; j < count; ++j) {
    const Box3& o = boxes[j];
    if (Top(o) != b.z || !FootprintInteriorsMeet(o, b)) continue;
    Box3 c = Intersection(o, b);
    c.z = 0;
    c.h = 0;
    s.area += int64_t{c.l} * c.w;
    s.supporters.push_back(j);
    s.contacts.push_back(c);
    for (int k = 0; k < 4; ++k) {
      if (o.x <= cxs[k] && cxs[k] < o.x + o.l && o.y <= cys[k] && cys[k] < o.y + o.w)
        corner[k] = true;
    }
  }
  for (bool c : corner) s.corners += c ? 1 : 0;
  return s;
}

std::vector<Point> ContactHull(const std::vector<Box3>& rects) {
  std::vector<Point> pts;
  pts.reserve(4 * rects.size());
  for (const Box3& r : rects) {
    pts.push_back({r.x, r.y});
    pts.push_back({int64_t{r.x} + r.l, r.y});
    pts.push_back({r.x, int64_t{r.y} + r.w});
    pts.push_back({int64_t{r.x} + r.l, int64_t{r.y} + r.w});
  }
  return ConvexHullOf(std::move(pts));
}

bool StrictlyInsideHullExact(const std::vector<Box3>& rects, int64_t px2, int64_t py2,
                             int shrink_tenths) {
  const std::vector<Point> hull = ContactHull(rects);
  const int64_t n = static_cast<int64_t>(hull.size());
  if (n < 3) return false;
  int64_t sx = 0, sy = 0;
  for (const Point& v : hull) {
    sx += v.first;
    sy += v.second;
  }
  // Shrunk vertex v + (s/10)(mean - v), scaled by 10n: (10 - s) n v + s S. The point p = p2 / 2
  // scaled by 10n is 5 n p2.
  std::vector<Point> w(n);
  for (int64_t k = 0; k < n; ++k) {
    w[k] = {(10 - shrink_tenths) * n * hull[k].first + shrink_tenths * sx,
            (10 - shrink_tenths) * n * hull[k].second + shrink_tenths * sy};
  }
  const Point q{5 * n * px2, 5 * n * py2};
  for (int64_t k = 0; k < n; ++k)
    if (Cross(w[k], w[(k + 1) % n], q) <= 0) return false;
  return true;
}

double ShrunkHullMargin(const std::vector<Box3>& rects, double px, double py) {
  const std::vector<Point> hull = ContactHull(rects);
  const int64_t n = static_cast<int64_t>(hull.size());
  if (n < 3) return -std::numeric_limits<double>::infinity();
  double sx = 0, sy = 0;
  for (const Point& v : hull) {
    sx += static_cast<double>(v.first);
    sy += static_cast<double>(v.second);
  }
  const double scale = 10.0 * static_cast<double>(n);
  std::vector<double> wx(n), wy(n);
  for (int64_t k = 0; k < n; ++k) {
    wx[k] = 9.0 * n * static_cast<double>(hull[k].first) + sx;
    wy[k] = 9.0 * n * static_cast<double>(hull[k].second) + sy;
  }
  const double qx = scale * px, qy = scale * py;
  double margin = std::numeric_limits<double>::infinity();
  for (int64_t k = 0; k < n; ++k) {
    const int64_t k2 = (k + 1) % n;
    const double ex = wx[k2] - wx[k], ey = wy[k2] - wy[k];
    const double cross = ex * (qy - wy[k]) - ey * (qx - wx[k]);
    margin = std::min(margin, cross / std::sqrt(ex * ex + ey * ey) / scale);
  }
  return margin;
}

PileResult EvaluatePile(const std::vector<PileBox>& pile, double tolerance) {
  return EvaluatePileView(PileView{&pile, nullptr}, tolerance);
}

// ---- Checker
// --------------------------------------------------------------------------------------

Checker::Checker(const Setting& setting, const ItemSequence& items, CheckerOptions options)
    : setting_(setting), items_(items) {
  const int32_t longest = std::max({setting.bin.l, setting.bin.w, setting.bin.h});
  tolerance_ = options.tolerance > 0 ? options.tolerance : 1e-9 * longest;
  const int64_t volume = int64_t{setting.bin.l} * setting.bin.w * setting.bin.h;
  use_voxels_ = options.overlap == CheckerOptions::OverlapMethod::kVoxels ||
                (options.overlap == CheckerOptions::OverlapMethod::kAuto && volume <= kMaxVoxels);
  if (use_voxels_) voxels_.assign(volume, -1);
}

int32_t Checker::LandingHeight(int32_t x, int32_t y, int32_t l, int32_t w) const {
  const Box3 f{x, y, 0, l, w, 1};
  int64_t z = 0;
  for (const Box3& o : boxes_)
    if (FootprintInteriorsMeet(o, f)) z = std::max(z, Top(o));
  return static_cast<int32_t>(z);
}

bool Checker::GripperRoom(const Box3& b) const {
  const GripperRule& g = setting_.gripper;
  const Size3 bin = setting_.bin;
  for (int axis = 0; axis < 2; ++axis) {  // 0: the fingers close along x, 1: along y
    bool room = true;
    for (int32_t cx = -g.fingers; cx < bin.l + g.fingers && room; ++cx)
      for (int32_t cy = -g.fingers; cy < bin.w + g.fingers && room; ++cy) {
        // Is cell (cx, cy) under a finger? Beside the box along the closing axis, within the
        // finger's span (centred on the box) across it.
        const int32_t a = axis == 0 ? cx : cy, c = axis == 0 ? cy : cx;
        const int32_t lo = axis == 0 ? b.x : b.y, len = axis == 0 ? b.l : b.w;
        const double centre = axis == 0 ? b.y + 0.5 * b.w : b.x + 0.5 * b.l;
        const bool beside =
            (a >= lo - g.fingers && a < lo) || (a >= lo + len && a < lo + len + g.fingers);
        const bool across =
            c < centre + 0.5 * g.finger_width && c + 1 > centre - 0.5 * g.finger_width;
        if (!beside || !across) continue;
        if (cx < 0 || cy < 0 || cx >= bin.l || cy >= bin.w) {
          if (g.walls) room = false;  // a wall stands there
          continue;
        }
        if (LandingHeight(cx, cy, 1, 1) > b.z + b.h - g.grip_depth) room = false;
      }
    if (room) return true;
  }
  return false;
}

Verdict Checker::Stability(const Box3& b, int32_t step, StepCheck* out) const {
  if (setting_.gripper.on() && !GripperRoom(b)) {
    if (out)
      out->violations.push_back(
          {step, ViolationKind::kGripper,
           "gripper: no room for the fingers beside box " + BoxString(b) + " along x or y"});
    return Verdict::kFail;
  }
  if (setting_.stability == StabilityRule::kNone || b.z == 0) return Verdict::kPass;
  const Support sup = ComputeSupportFromBoxes(boxes_, num_placed(), b);
  const int64_t area = int64_t{b.l} * b.w;
  auto fail = [&](ViolationKind kind, std::string msg) {
    if (out) out->violations.push_back({step, kind, std::move(msg)});
    return Verdict::kFail;
  };

  if (setting_.stability == StabilityRule::kZhaoArea) {
    // > 95%, or > 80% with exactly 3 corner cells, or > 60% with all 4 (integer exact).
    const int64_t s100 = 100 * sup.area;
    if (s100 > 95 * area) return Verdict::kPass;
    if (sup.corners == 3 && s100 > 80 * area) return Verdict::kPass;
    if (sup.corners == 4 && s100 > 60 * area) return Verdict::kPass;
    if (!out) return Verdict::kFail;
    return fail(ViolationKind::kStability,
                "zhao-area: box " + BoxString(b) + " has supported area " +
                    Percent(sup.area, area) + " with " + std::to_string(sup.corners) +
                    "/4 corner cells supported; needs > 95%, or > 80% with 3 corners, or > 60% "
                    "with 4 corners");
  }

  if (setting_.stability == StabilityRule::kComHull) {
    if (2 * sup.area > area) return Verdict::kPass;
    const int64_t px2 = 2 * int64_t{b.x} + b.l, py2 = 2 * int64_t{b.y} + b.w;
    if (StrictlyInsideHullExact(sup.contacts, px2, py2, 0)) return Verdict::kPass;
    if (!out) return Verdict::kFail;
    return fail(ViolationKind::kStability,
                "com-hull: box " + BoxString(b) + " has supported area " + Percent(sup.area, area) +
                    " (needs > 50%) and its centre (" + Fmt(0.5 * px2) + ", " + Fmt(0.5 * py2) +
                    ") is not strictly inside the hull " + HullString(ContactHull(sup.contacts)) +
                    " of its contacts " + ContactsString(sup.supporters, sup.contacts));
  }

  // pct-massflow. The new box carries nothing: its own test is exact and decides early.
  const int64_t px2 = 2 * int64_t{b.x} + b.l, py2 = 2 * int64_t{b.y} + b.w;
  const bool own_ok = !sup.contacts.empty() && StrictlyInsideHullExact(sup.contacts, px2, py2, 1);
  if (!own_ok && !out) return Verdict::kFail;
  const int32_t k = num_placed();
  const double density = k < static_cast<int32_t>(items_.size()) ? items_[k].density : 1.0;
  PileBox extra{b, static_cast<double>(b.Volume()) * density, sup.supporters, sup.contacts};
  const PileResult res = EvaluatePileView(PileView{&pile_, &extra}, tolerance_);
  Verdict overall = Verdict::kPass;
  auto describe = [&](int32_t i) {
    const PileBox& p = i < k ? pile_[i] : extra;
    std::ostringstream os;
    os << "stack mass " << Fmt(res.stack_mass[i]) << " (own " << Fmt(p.mass)
       << "), centre of mass (" << Fmt(res.com_x[i]) << ", " << Fmt(res.com_y[i])
       << "), distance to the 10%-shrunk hull " << HullString(ContactHull(p.contacts)) << " = "
       << Fmt(res.margin[i]) << " (tolerance " << Fmt(tolerance_) << "), contacts "
       << ContactsString(p.supporters, p.contacts);
    return os.str();
  };
  for (int32_t i = 0; i <= k; ++i) {
    const Verdict before = i < k ? pile_verdict_[i] : Verdict::kPass;
    const Verdict now = res.verdict[i];
    if (now == Verdict::kFail && before != Verdict::kFail) {
      overall = Verdict::kFail;
      if (out) {
        if (i == k) {
          out->violations.push_back(
              {step, ViolationKind::kStability,
               "pct-massflow: new box " + BoxString(b) + " unstable: " + describe(i)});
        } else {
          out->violations.push_back({step, ViolationKind::kPileStability,
                                     "pct-massflow: placing " + BoxString(b) + " makes box " +
                                         std::to_string(i) + " (" + BoxString(pile_[i].box) +
                                         ") unstable: " + describe(i)});
        }
      }
    } else if (now == Verdict::kBorderline && before == Verdict::kPass) {
      if (overall == Verdict::kPass) overall = Verdict::kBorderline;
      if (out) {
        out->borderline.push_back(
            {step, i == k ? ViolationKind::kStability : ViolationKind::kPileStability,
             "pct-massflow: box " + std::to_string(i) + " (" + BoxString(i < k ? pile_[i].box : b) +
                 ") is within rounding distance of a boundary: " + describe(i)});
      }
    }
  }
  return overall;
}

StepCheck Checker::Evaluate(const Box3& b) const {
  StepCheck out;
  const int32_t k = num_placed();
  const Size3 bin = setting_.bin;
  auto add = [&](ViolationKind kind, std::string msg) {
    out.violations.push_back({k, kind, std::move(msg)});
  };
  const Size3 placed{b.l, b.w, b.h};
  if (k >= static_cast<int32_t>(items_.size())) {
    add(ViolationKind::kSequence, "placement " + std::to_string(k) + " (" + BoxString(b) +
                                      ") but the sequence has only " +
                                      std::to_string(items_.size()) + " items");
  } else if (!OrientationAllowed(items_[k].size, placed, setting_.orientation_count)) {
    const Size3& s = items_[k].size;
    add(ViolationKind::kOrientation,
        "placed size " + std::to_string(b.l) + "x" + std::to_string(b.w) + "x" +
            std::to_string(b.h) + " is not item " + std::to_string(k) + " (" + std::to_string(s.l) +
            "x" + std::to_string(s.w) + "x" + std::to_string(s.h) + ") in orientation set " +
            std::to_string(setting_.orientation_count));
  }
  bool geometry_ok = true;
  if (b.l <= 0 || b.w <= 0 || b.h <= 0) {
    add(ViolationKind::kContainment, "non-positive size in " + BoxString(b));
    return out;  // nothing else is meaningful
  }
  if (b.x < 0 || b.y < 0 || b.z < 0 || int64_t{b.x} + b.l > bin.l || int64_t{b.y} + b.w > bin.w ||
      int64_t{b.z} + b.h > bin.h) {
    geometry_ok = false;
    add(ViolationKind::kContainment,
        BoxString(b) + " is not inside the bin " + std::to_string(bin.l) + "x" +
            std::to_string(bin.w) + "x" + std::to_string(bin.h) + " (spans [" +
            std::to_string(b.x) + "," + std::to_string(b.x + b.l) + ")x[" + std::to_string(b.y) +
            "," + std::to_string(b.y + b.w) + ")x[" + std::to_string(b.z) + "," +
            std::to_string(b.z + b.h) + "))");
  }
  // Overlap.
  std::vector<int32_t> hit;
  if (use_voxels_) {
    const int32_t x1 = std::max(b.x, 0), x2 = std::min(b.x + b.l, bin.l);
    const int32_t y1 = std::max(b.y, 0), y2 = std::min(b.y + b.w, bin.w);
    const int32_t z1 = std::max(b.z, 0), z2 = std::min(b.z + b.h, bin.h);
    for (int32_t x = x1; x < x2; ++x)
      for (int32_t y = y1; y < y2; ++y)
        for (int32_t z = z1; z < z2; ++z) {
          const int32_t owner = voxels_[(int64_t{x} * bin.w + y) * bin.h + z];
          if (owner >= 0 && std::find(hit.begin(), hit.end(), owner) == hit.end())
            hit.push_back(owner);
        }
    std::sort(hit.begin(), hit.end());
  } else {
    for (int32_t j = 0; j < k; ++j)
      if (VolumesMeet(boxes_[j], b)) hit.push_back(j);
  }
  for (int32_t j : hit) {
    geometry_ok = false;
    const Box3 in = Intersection(boxes_[j], b);
    add(ViolationKind::kOverlap, BoxString(b) + " overlaps box " + std::to_string(j) + " (" +
                                     BoxString(boxes_[j]) + ") in " + BoxString(in) + " (" +
                                     std::to_string(in.Volume()) + " units^3, by " +
                                     (use_voxels_ ? "voxels" : "pairwise test") + ")");
  }
  const int32_t land = LandingHeight(b.x, b.y, b.l, b.w);
  if (b.z != land) {
    geometry_ok = false;
    add(ViolationKind::kLanding,
        BoxString(b) + " has z=" + std::to_string(b.z) + " but the landing height under its " +
            "footprint is " + std::to_string(land) +
            (b.z > land ? " (floating " + std::to_string(b.z - land) + " units above)"
                        : " (sunk " + std::to_string(land - b.z) + " units into the pile)"));
  }
  if (geometry_ok) Stability(b, k, &out);
  return out;
}

StepCheck Checker::Place(const Box3& b) {
  StepCheck out = Evaluate(b);
  const int32_t k = num_placed();
  for (const auto& v : out.violations) report_.violations.push_back(v);
  for (const auto& v : out.borderline) report_.borderline.push_back(v);

  // Append to the pile.
  const Support sup = ComputeSupportFromBoxes(boxes_, k, b);
  const double density = k < static_cast<int32_t>(items_.size()) ? items_[k].density : 1.0;
  boxes_.push_back(b);
  if (use_voxels_ && b.l > 0 && b.w > 0 && b.h > 0) {
    const Size3 bin = setting_.bin;
    const int32_t x1 = std::max(b.x, 0), x2 = std::min(b.x + b.l, bin.l);
    const int32_t y1 = std::max(b.y, 0), y2 = std::min(b.y + b.w, bin.w);
    const int32_t z1 = std::max(b.z, 0), z2 = std::min(b.z + b.h, bin.h);
    for (int32_t x = x1; x < x2; ++x)
      for (int32_t y = y1; y < y2; ++y)
        for (int32_t z = z1; z < z2; ++z) {
          int32_t& v = voxels_[(int64_t{x} * bin.w + y) * bin.h + z];
          if (v < 0) v = k;
        }
  }
  if (setting_.stability == StabilityRule::kPctMassflow) {
    pile_.push_back({b, static_cast<double>(b.Volume()) * density, sup.supporters, sup.contacts});
    const PileResult res = EvaluatePile(pile_, tolerance_);
    pile_verdict_ = res.verdict;
  }
  report_.num_placements = num_placed();
  report_.packed_volume += b.Volume();
  report_.utilization =
      static_cast<double>(report_.packed_volume) / static_cast<double>(setting_.BinVolume());
  return out;
}

void Checker::CheckUtilization(double reported) {
  const double mine =
      static_cast<double>(report_.packed_volume) / static_cast<double>(setting_.BinVolume());
  if (reported != mine) {
    report_.violations.push_back({-1, ViolationKind::kUtilization,
                                  "reported utilization " + Fmt(reported) + " but packed volume " +
                                      std::to_string(report_.packed_volume) + " / bin volume " +
                                      std::to_string(setting_.BinVolume()) + " = " + Fmt(mine)});
  }
}

std::vector<Box3> Checker::FeasiblePlacements(std::vector<Box3>* borderline) const {
  std::vector<Box3> out;
  const int32_t k = num_placed();
  if (k >= static_cast<int32_t>(items_.size())) return out;
  const Size3 bin = setting_.bin;
  for (const Size3& s : AllowedSizes(items_[k].size, setting_.orientation_count)) {
    for (int32_t x = 0; x + s.l <= bin.l; ++x)
      for (int32_t y = 0; y + s.w <= bin.w; ++y) {
        const int32_t z = LandingHeight(x, y, s.l, s.w);
        if (int64_t{z} + s.h > bin.h) continue;
        const Box3 b{x, y, z, s.l, s.w, s.h};
        const Verdict v = Stability(b, k, nullptr);
        if (v == Verdict::kPass)
          out.push_back(b);
        else if (v == Verdict::kBorderline && borderline)
          borderline->push_back(b);
      }
  }
  return out;
}

bool Checker::HasFeasiblePlacement() const {
  const int32_t k = num_placed();
  if (k >= static_cast<int32_t>(items_.size())) return false;
  const Size3 bin = setting_.bin;
  for (const Size3& s : AllowedSizes(items_[k].size, setting_.orientation_count))
    for (int32_t x = 0; x + s.l <= bin.l; ++x)
      for (int32_t y = 0; y + s.w <= bin.w; ++y) {
        const int32_t z = LandingHeight(x, y, s.l, s.w);
        if (int64_t{z} + s.h > bin.h) continue;
        if (Stability({x, y, z, s.l, s.w, s.h}, k, nullptr) == Verdict::kPass) return true;
      }
  return false;
}

CheckReport CheckEpisode(const Setting& setting, const ItemSequence& items,
                         const std::vector<Box3>& placements, CheckerOptions options) {
  Checker checker(setting, items, options);
  for (const Box3& b : placements) checker.Place(b);
  return checker.report();
}

CheckReport CheckEpisode(const Setting& setting, const ItemSequence& items,
                         const std::vector<Box3>& placements, double reported_utilization,
                         CheckerOptions options) {
  Checker checker(setting, items, options);
  for (const Box3& b : placements) checker.Place(b);
  checker.CheckUtilization(reported_utilization);
  return checker.report();
}

}  // namespace packtree::testing
