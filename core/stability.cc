#include "core/stability.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/internal/stability_access.h"

namespace packtree {

namespace {

// The snap distance of pct-massflow decisions on a loaded stack's centre, in doubled coordinates
// per unit of the bin's longest side: 1e-9 x the longest side in doubled coordinates, i.e. 0.5e-9
// x the longest side in bin units, half the independent checker's "near" band
// (tests/core/checker.h), so that core and checker never decide a snapped case differently
// without the checker calling it borderline.
constexpr double kSnapPerLongestSide = 1e-9;

// Contacts of `b` at b.z: the boxes whose top is b.z and whose footprint meets b's (positive
// area), with the overlap rectangles. Returns the count.
int FindContacts(const PackingState& s, const Box3& b, Workspace& ws) {
  int k = 0;
  const int cap = static_cast<int>(ws.contact_lower.size());
  const int32_t* bx = s.box_x();
  const int32_t* by = s.box_y();
  const int32_t* bz = s.box_z();
  const int32_t* bl = s.box_l();
  const int32_t* bw = s.box_w();
  const int32_t* bh = s.box_h();
  for (int32_t i = 0; i < s.num_boxes(); ++i) {
    if (bz[i] + bh[i] != b.z) continue;
    const int32_t x1 = std::max(b.x, bx[i]), x2 = std::min(b.x2(), bx[i] + bl[i]);
    if (x1 >= x2) continue;
    const int32_t y1 = std::max(b.y, by[i]), y2 = std::min(b.y2(), by[i] + bw[i]);
    if (y1 >= y2) continue;
    PACKTREE_CHECK_MSG(k < cap, "more supporters than capacity.max_supporters");
    ws.contact_lower[k] = i;
    ws.contact_x[k] = x1;
    ws.contact_y[k] = y1;
    ws.contact_l[k] = x2 - x1;
    ws.contact_w[k] = y2 - y1;
    ++k;
  }
  return k;
}

int64_t Cross(int64_t ox, int64_t oy, int64_t ax, int64_t ay, int64_t bx, int64_t by) {
  return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox);
}

// Splits rectangle shares of a stack (mass m, centre (cx, cy) in doubled coordinates) among the
// k contact rectangles: out_m[j] at the point (out_x[j], out_y[j]) (doubled coordinates). `tol`
// (doubled coordinates) is the snap distance: a centre within tol of a rectangle's side is on it
// (not strictly inside), and a least-squares row whose centre projects within tol of c_i is a
// zero row (see kSnapPerLongestSide).
void DistributeLoad(const int32_t* rx, const int32_t* ry, const int32_t* rl, const int32_t* rw,
                    int k, double m, double cx, double cy, double tol, double* out_m, double* out_x,
                    double* out_y, Workspace& ws) {
  for (int j = 0; j < k; ++j) {
    out_m[j] = 0.0;
    out_x[j] = 2.0 * rx[j] + rl[j];
    out_y[j] = 2.0 * ry[j] + rw[j];
  }
  // A supporter whose contact rectangle strictly contains the centre takes the whole stack.
  for (int j = 0; j < k; ++j) {
    if (k == 1 || (cx - 2.0 * rx[j] > tol && 2.0 * (rx[j] + rl[j]) - cx > tol &&
                   cy - 2.0 * ry[j] > tol && 2.0 * (ry[j] + rw[j]) - cy > tol)) {
      out_m[j] = m;
      out_x[j] = cx;
      out_y[j] = cy;
      return;
    }
  }
  if (k == 2) {  // lever rule along the line through the two contact centres
    const double bx = out_x[0] - out_x[1], by = out_y[0] - out_y[1];
    const double len2 = bx * bx + by * by;
    out_m[0] = m * std::abs((cx - out_x[1]) * bx + (cy - out_y[1]) * by) / len2;
    out_m[1] = m * std::abs((cx - out_x[0]) * bx + (cy - out_y[0]) * by) / len2;
    return;
  }
  // Least squares over the pairwise lever ratios plus "ratios sum to 1", solved through the normal
  // equations with a tiny ridge (the minimum-norm solution in the limit).
  double* ata = ws.lsq_ata.data();
  double* atb = ws.lsq_atb.data();
  double* r = ws.lsq_ratio.data();
  std::fill(ata, ata + k * k, 1.0);  // the all-ones row
  std::fill(atb, atb + k, 1.0);
  for (int i = 0; i < k - 1; ++i)
    for (int j = i + 1; j < k; ++j) {
      const double bx = out_x[i] - out_x[j], by = out_y[i] - out_y[j];
      const double molecular = (cx - out_x[i]) * bx + (cy - out_y[i]) * by;
      // molecular / |c_i - c_j| is the distance of the centre's projection from c_i.
      if (molecular == 0.0 || molecular * molecular <= tol * tol * (bx * bx + by * by)) continue;
      const double cj = -std::abs((cx - out_x[j]) * bx + (cy - out_y[j]) * by) / molecular;
      ata[i * k + i] += 1.0;
      ata[i * k + j] += cj;
      ata[j * k + i] += cj;
      ata[j * k + j] += cj * cj;
    }
  double trace = 0.0;
  for (int i = 0; i < k; ++i) trace += ata[i * k + i];
  for (int i = 0; i < k; ++i) ata[i * k + i] += 1e-12 * trace;
  // Cholesky in place (lower triangle), then two triangular solves.
  for (int j = 0; j < k; ++j) {
    double d = ata[j * k + j];
    for (int p = 0; p < j; ++p) d -= ata[j * k + p] * ata[j * k + p];
    d = std::sqrt(std::max(d, 1e-300));
    ata[j * k + j] = d;
    for (int i = j + 1; i < k; ++i) {
      double v = ata[i * k + j];
      for (int p = 0; p < j; ++p) v -= ata[i * k + p] * ata[j * k + p];
      ata[i * k + j] = v / d;
    }
  }
  for (int i = 0; i < k; ++i) {
    double v = atb[i];
    for (int p = 0; p < i; ++p) v -= ata[i * k + p] * r[p];
    r[i] = v / ata[i * k + i];
  }
  for (int i = k - 1; i >= 0; --i) {
    double v = r[i];
    for (int p = i + 1; p < k; ++p) v -= ata[p * k + i] * r[p];
    r[i] = v / ata[i * k + i];
  }
  for (int j = 0; j < k; ++j) out_m[j] = m * r[j];
}

}  // namespace

bool InsideShrunkHull(const int32_t* rx, const int32_t* ry, const int32_t* rl, const int32_t* rw,
                      int n, double px2, double py2, int shrink_tenths, Workspace& ws,
                      double margin) {
  // Hull of the rectangle corners in doubled coordinates (Andrew's monotone chain, CCW, no
  // collinear vertices). Points are packed x << 32 | y for one integer sort.
  int64_t* keys = ws.pts_x.data();
  int np = 0;
  for (int j = 0; j < n; ++j) {
    const int64_t x0 = 2 * int64_t{rx[j]}, x1 = 2 * (int64_t{rx[j]} + rl[j]);
    const int64_t y0 = 2 * int64_t{ry[j]}, y1 = 2 * (int64_t{ry[j]} + rw[j]);
    keys[np++] = (x0 << 32) | y0;
    keys[np++] = (x0 << 32) | y1;
    keys[np++] = (x1 << 32) | y0;
    keys[np++] = (x1 << 32) | y1;
  }
  std::sort(keys, keys + np);
  np = static_cast<int>(std::unique(keys, keys + np) - keys);
  int64_t* hx = ws.hull_x.data();
  int64_t* hy = ws.hull_y.data();
  int h = 0;
  auto px = [&](int i) { return keys[i] >> 32; };
  auto py = [&](int i) { return keys[i] & 0xffffffffll; };
  for (int i = 0; i < np; ++i) {  // lower hull
    while (h >= 2 && Cross(hx[h - 2], hy[h - 2], hx[h - 1], hy[h - 1], px(i), py(i)) <= 0) --h;
    hx[h] = px(i);
    hy[h] = py(i);
    ++h;
  }
  for (int i = np - 2, lower = h + 1; i >= 0; --i) {  // upper hull
    while (h >= lower && Cross(hx[h - 2], hy[h - 2], hx[h - 1], hy[h - 1], px(i), py(i)) <= 0) --h;
    hx[h] = px(i);
    hy[h] = py(i);
    ++h;
  }
  const int k = h - 1;  // the last vertex repeats the first
  if (k < 3) return false;
  // Shrink toward the vertex mean c = S / k: v' = v - t/10 (v - c). Scaled by 10 k, the vertices
  // are the integers (10 - t) k v + t S and the point is 10 k p.
  int64_t sx = 0, sy = 0;
  for (int i = 0; i < k; ++i) {
    sx += hx[i];
    sy += hy[i];
  }
  const int64_t a = int64_t{10 - shrink_tenths} * k, c = shrink_tenths;
  const bool integral = px2 == std::floor(px2) && py2 == std::floor(py2) &&
                        std::abs(px2) < 0x1p40 && std::abs(py2) < 0x1p40;
  if (integral && margin <= 0.0) {
    const __int128 qx = __int128{10 * k} * static_cast<int64_t>(px2);
    const __int128 qy = __int128{10 * k} * static_cast<int64_t>(py2);
    for (int i = 0; i < k; ++i) {
      const __int128 ax = __int128{a} * hx[i] + c * sx;
      const __int128 ay = __int128{a} * hy[i] + c * sy;
      const __int128 bx = __int128{a} * hx[i + 1] + c * sx;
      const __int128 by = __int128{a} * hy[i + 1] + c * sy;
      if ((bx - ax) * (qy - ay) - (by - ay) * (qx - ax) <= 0) return false;
    }
    return true;
  }
  const double qx = 10.0 * k * px2, qy = 10.0 * k * py2;
  // In these coordinates (scaled by 10 k) the cross product is 10 k x |edge| x the point's
  // distance to the edge's line, so "distance > margin" is cross > 10 k margin |edge|.
  const double m2 = (10.0 * k * margin) * (10.0 * k * margin);
  for (int i = 0; i < k; ++i) {
    const double ax = static_cast<double>(a * hx[i] + c * sx);
    const double ay = static_cast<double>(a * hy[i] + c * sy);
    const double bx = static_cast<double>(a * hx[i + 1] + c * sx);
    const double by = static_cast<double>(a * hy[i + 1] + c * sy);
    const double cross = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax);
    if (cross <= 0.0) return false;
    if (m2 > 0.0 && cross * cross <= m2 * ((bx - ax) * (bx - ax) + (by - ay) * (by - ay)))
      return false;
  }
  return true;
}

SupportStats ComputeSupportReference(const PackingState& s, const Box3& b) {
  SupportStats st;
  if (b.z == 0) return st;
  const int32_t cx[4] = {b.x, b.x2() - 1, b.x, b.x2() - 1};
  const int32_t cy[4] = {b.y, b.y, b.y2() - 1, b.y2() - 1};
  bool corner[4] = {false, false, false, false};
  for (int32_t i = 0; i < s.num_boxes(); ++i) {
    const Box3 o = s.box(i);
    if (o.z2() != b.z) continue;
    st.supported_area += FootprintOverlapArea(o, b);
    for (int c = 0; c < 4; ++c)
      if (cx[c] >= o.x && cx[c] < o.x2() && cy[c] >= o.y && cy[c] < o.y2()) corner[c] = true;
  }
  for (bool c : corner) st.supported_corners += c;
  return st;
}

SupportStats ComputeSupport(const PackingState& s, const Box3& b) {
  if (!s.has_height_map() || int64_t{b.l} * b.w > 4 * int64_t{s.num_boxes()})
    return ComputeSupportReference(s, b);
  SupportStats st;
  if (b.z == 0) return st;
  for (int32_t x = b.x; x < b.x2(); ++x)
    for (int32_t y = b.y; y < b.y2(); ++y) st.supported_area += s.HeightAt(x, y) == b.z;
  st.supported_corners = (s.HeightAt(b.x, b.y) == b.z) + (s.HeightAt(b.x2() - 1, b.y) == b.z) +
                         (s.HeightAt(b.x, b.y2() - 1) == b.z) +
                         (s.HeightAt(b.x2() - 1, b.y2() - 1) == b.z);
  return st;
}

namespace {

bool ZhaoArea(const Box3& b, const SupportStats& st) {
  if (b.z == 0) return true;
  const int64_t area = int64_t{b.l} * b.w;
  const int64_t sup = st.supported_area;
  if (sup * 100 > area * 95) return true;
  if (st.supported_corners == 3 && sup * 100 > area * 80) return true;
  if (st.supported_corners == 4 && sup * 100 > area * 60) return true;
  return false;
}

bool ComHull(const PackingState& s, const Box3& b, const SupportStats& st, Workspace& ws) {
  if (b.z == 0) return true;
  if (st.supported_area * 2 > int64_t{b.l} * b.w) return true;
  const int k = FindContacts(s, b, ws);
  return InsideShrunkHull(ws.contact_x.data(), ws.contact_y.data(), ws.contact_l.data(),
                          ws.contact_w.data(), k, 2.0 * b.x + b.l, 2.0 * b.y + b.w, 0, ws);
}

}  // namespace

bool StabilityAccess::Massflow(const PackingState& s, const Box3& b, float density, Workspace& ws,
                               PackingState* commit) {
  // Snap distance for decisions on a loaded stack's centre (core/stability.h), doubled coordinates.
  const Size3& bin = s.setting().bin;
  const double tol = kSnapPerLongestSide * std::max({bin.l, bin.w, bin.h});
  const double own_m = static_cast<double>(b.Volume()) * density;
  const double own_x = 2.0 * b.x + b.l, own_y = 2.0 * b.y + b.w;
  const int32_t self = commit ? s.num_boxes() - 1 : -1;
  if (b.z == 0) {
    if (commit) {
      commit->stack_m_[self] = own_m;
      commit->stack_mx_[self] = own_m * own_x;
      commit->stack_my_[self] = own_m * own_y;
    }
    return true;
  }
  const int k = FindContacts(s, b, ws);
  bool stable =
      k > 0 && InsideShrunkHull(ws.contact_x.data(), ws.contact_y.data(), ws.contact_l.data(),
                                ws.contact_w.data(), k, own_x, own_y, 1, ws);
  if (!stable && !commit) return false;
  // The new box's loads go to the scratch slots after the committed edges.
  const int32_t base =
      static_cast<int32_t>(ws.new_load_m.size()) - static_cast<int32_t>(ws.contact_lower.size());
  double* nm = ws.new_load_m.data();
  double* nx = ws.new_load_x.data();
  double* ny = ws.new_load_y.data();
  DistributeLoad(ws.contact_x.data(), ws.contact_y.data(), ws.contact_l.data(), ws.contact_w.data(),
                 k, own_m, own_x, own_y, tol, nm + base, nx + base, ny + base, ws);
  int n_touched = 0;
  auto touch = [&](int32_t lower, double dm, double dmx, double dmy) {
    if (!ws.touched[lower]) {
      ws.touched[lower] = 1;
      ws.touched_list[n_touched++] = lower;
    }
    ws.delta_m[lower] += dm;
    ws.delta_mx[lower] += dmx;
    ws.delta_my[lower] += dmy;
  };
  for (int j = 0; j < k; ++j)
    touch(ws.contact_lower[j], nm[base + j], nm[base + j] * nx[base + j],
          nm[base + j] * ny[base + j]);
  if (commit) {  // record the new box's edges now; FindContacts scratch is reused below
    const int32_t e0 = commit->n_edges_;  // CommitSupport checked the capacity
    for (int j = 0; j < k; ++j) {
      const int32_t e = e0 + j;
      commit->edge_lower_[e] = ws.contact_lower[j];
      commit->erx_[e] = ws.contact_x[j];
      commit->ery_[e] = ws.contact_y[j];
      commit->erl_[e] = ws.contact_l[j];
      commit->erw_[e] = ws.contact_w[j];
      commit->load_m_[e] = nm[base + j];
      commit->load_x_[e] = nx[base + j];
      commit->load_y_[e] = ny[base + j];
    }
  }
  // Pass the changes down, highest supporter first, so that each box is checked once with every
  // load from above already applied (supporters' tops are strictly lower than their loads').
  const int32_t* bz = s.box_z();
  const int32_t* bh = s.box_h();
  for (;;) {
    int32_t u = -1;
    for (int t = 0; t < n_touched; ++t) {
      const int32_t c = ws.touched_list[t];
      if (ws.touched[c] == 1 && (u < 0 || bz[c] + bh[c] > bz[u] + bh[u])) u = c;
    }
    if (u < 0) break;
    ws.touched[u] = 2;
    const double dm = ws.delta_m[u], dmx = ws.delta_mx[u], dmy = ws.delta_my[u];
    if (dm == 0.0 && dmx == 0.0 && dmy == 0.0) continue;
    const double sm = s.stack_mass(u) + dm;
    const double smx = s.stack_moment_x(u) + dmx, smy = s.stack_moment_y(u) + dmy;
    if (commit) {
      commit->stack_m_[u] = sm;
      commit->stack_mx_[u] = smx;
      commit->stack_my_[u] = smy;
    }
    const int32_t ku = s.edge_count(u);
    if (ku == 0) continue;  // on the floor
    const int32_t e0 = s.edge_begin(u);
    // The rule tests the centre only; a negative stack mass (possible with the reference's
    // least-squares rows) is not itself a failure. A stack whose mass cancels to (nearly) zero
    // has no meaningful centre: unstable. "Nearly" is 1e-9 of the box's own mass, far above the
    // rounding of the load sums and far below any real load.
    const double own_u = static_cast<double>(s.box(u).Volume()) * s.density(u);
    const double cx = smx / sm, cy = smy / sm;
    if (std::abs(sm) <= 1e-9 * own_u || !InsideShrunkHull(&s.erx_[e0], &s.ery_[e0], &s.erl_[e0],
                                                          &s.erw_[e0], ku, cx, cy, 1, ws, tol)) {
      stable = false;
      if (!commit) break;
    }
    DistributeLoad(&s.erx_[e0], &s.ery_[e0], &s.erl_[e0], &s.erw_[e0], ku, sm, cx, cy, tol, nm + e0,
                   nx + e0, ny + e0, ws);
    for (int32_t e = e0; e < e0 + ku; ++e) {
      touch(s.edge_lower_[e], nm[e] - s.load_m_[e], nm[e] * nx[e] - s.load_m_[e] * s.load_x_[e],
            nm[e] * ny[e] - s.load_m_[e] * s.load_y_[e]);
      if (commit) {
        commit->load_m_[e] = nm[e];
        commit->load_x_[e] = nx[e];
        commit->load_y_[e] = ny[e];
      }
    }
  }
  for (int t = 0; t < n_touched; ++t) {
    const int32_t c = ws.touched_list[t];
    ws.touched[c] = 0;
    ws.delta_m[c] = ws.delta_mx[c] = ws.delta_my[c] = 0.0;
  }
  if (commit) {
    commit->stack_m_[self] = own_m;
    commit->stack_mx_[self] = own_m * own_x;
    commit->stack_my_[self] = own_m * own_y;
  }
  return stable;
}

Status StabilityAccess::CommitSupport(PackingState& s, int32_t index, Workspace& ws) {
  const Box3 b = s.box(index);
  // Contacts are searched among the boxes placed before `index` (its own top is above b.z).
  const int k = b.z == 0 ? 0 : FindContacts(s, b, ws);
  if (s.n_edges_ + k > static_cast<int32_t>(s.edge_lower_.size()))
    return CapacityExceeded("setting '" + s.setting().name + "': more than " +
                            std::to_string(s.edge_lower_.size()) +
                            " support edges; raise capacity.max_support_edges");
  Massflow(s, b, s.density(index), ws, &s);
  s.edge_begin_[index] = s.n_edges_;
  s.edge_count_[index] = k;
  s.n_edges_ += k;
  return Status::Ok();
}

namespace {

// Setting::gripper: room for the fingers on both sides of `b` along x or along y. `landing` is
// the state's LandingHeight or LandingHeightReference (the highest top under a footprint).
template <typename Landing>
bool GripperFits(const PackingState& s, const Box3& b, Landing landing) {
  const GripperRule& g = s.setting().gripper;
  if (!g.on()) return true;
  const Size3& bin = s.setting().bin;
  const int32_t limit = b.z + b.h - g.grip_depth;  // the strips' tops may reach this
  // along_x: the fingers close along x (strips at x - fingers and x + l), else along y.
  for (const bool along_x : {false, true}) {
    const int32_t lo = along_x ? b.x : b.y, side = along_x ? b.l : b.w,
                  room = along_x ? bin.l : bin.w;
    const int32_t across0 = along_x ? b.y : b.x, across = along_x ? b.w : b.l;
    const int32_t across_room = along_x ? bin.w : bin.l;
    // The finger's span across, centred on the box: cells j with 2j < 2c + fw, 2j + 2 > 2c - fw.
    const int32_t c2 = 2 * across0 + across;
    const int32_t j0 = std::max<int32_t>(0, (c2 - g.finger_width) / 2);
    const int32_t j1 = std::min<int32_t>(across_room, (c2 + g.finger_width + 1) / 2);
    bool fits = true;
    for (const int32_t start : {lo - g.fingers, lo + side}) {
      const int32_t a0 = std::max<int32_t>(0, start), a1 = std::min(room, start + g.fingers);
      if (g.walls && (start < 0 || start + g.fingers > room)) fits = false;
      if (!fits || a1 <= a0 || j1 <= j0) continue;  // the strip is outside the bin: free
      const int32_t top =
          along_x ? landing(a0, j0, a1 - a0, j1 - j0) : landing(j0, a0, j1 - j0, a1 - a0);
      if (top > limit) fits = false;
    }
    if (fits) return true;
  }
  return false;
}

}  // namespace

bool IsStable(const PackingState& s, const Box3& b, float density, Workspace& ws) {
  if (!GripperFits(s, b, [&](int32_t x, int32_t y, int32_t l, int32_t w) {
        return s.LandingHeight(x, y, l, w);
      }))
    return false;
  switch (s.setting().stability) {
    case StabilityRule::kNone:
      return true;
    case StabilityRule::kZhaoArea:
      return ZhaoArea(b, ComputeSupport(s, b));
    case StabilityRule::kComHull:
      return ComHull(s, b, ComputeSupport(s, b), ws);
    case StabilityRule::kPctMassflow:
      return StabilityAccess::Massflow(s, b, density, ws, nullptr);
  }
  return false;
}

bool IsStableReference(const PackingState& s, const Box3& b, float density, Workspace& ws) {
  if (!GripperFits(s, b, [&](int32_t x, int32_t y, int32_t l, int32_t w) {
        return s.LandingHeightReference(x, y, l, w);
      }))
    return false;
  switch (s.setting().stability) {
    case StabilityRule::kNone:
      return true;
    case StabilityRule::kZhaoArea:
      return ZhaoArea(b, ComputeSupportReference(s, b));
    case StabilityRule::kComHull:
      return ComHull(s, b, ComputeSupportReference(s, b), ws);
    case StabilityRule::kPctMassflow:
      return StabilityAccess::Massflow(s, b, density, ws, nullptr);
  }
  return false;
}

}  // namespace packtree
