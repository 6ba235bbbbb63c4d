#include "core/candidates.h"

#include <algorithm>
#include <numeric>
#include <string>

#include "core/stability.h"

namespace packtree {

CandidateSet::CandidateSet(int32_t cap) : capacity(cap) {
  for (auto* v : {&x, &y, &z, &l, &w, &h, &order}) v->resize(cap);
  orientation.resize(cap);
  source.resize(cap);
  support.resize(cap);
  gap.resize(cap);
}

void CandidateSet::CopyFrom(const CandidateSet& o) {
  PACKTREE_CHECK(capacity >= o.n);
  auto copy = [&](const auto& src, auto& dst) { std::copy_n(src.begin(), o.n, dst.begin()); };
  copy(o.x, x);
  copy(o.y, y);
  copy(o.z, z);
  copy(o.l, l);
  copy(o.w, w);
  copy(o.h, h);
  copy(o.orientation, orientation);
  copy(o.source, source);
  copy(o.support, support);
  copy(o.gap, gap);
  copy(o.order, order);
  n = o.n;
  feasible_total = o.feasible_total;
}

namespace {

// Streams anchors through dedup, drop, containment, stability and the reservoir.
class CandidateSink {
 public:
  CandidateSink(const PackingState& s, const Item& item, Workspace& ws, Rng& rng, CandidateSet* out)
      : s_(s),
        bin_(s.setting().bin),
        item_(item),
        ws_(ws),
        rng_(rng),
        out_(out),
        cap_(std::min(out->capacity, s.setting().capacity.max_candidates)) {}

  // Offers the anchor (x, y) for distinct orientation u. Returns false when the anchor budget is
  // exhausted.
  bool Offer(int32_t x, int32_t y, int u, const Size3& d, int8_t orientation) {
    if (x < 0 || y < 0 || x + d.l > bin_.l || y + d.w > bin_.w) return true;
    const uint64_t key = uint64_t(x) | (uint64_t(y) << 24) | (uint64_t(u) << 48);
    switch (ws_.InsertSeen(key)) {
      case Workspace::Seen::kDuplicate:
        return true;
      case Workspace::Seen::kFull:
        return false;
      case Workspace::Seen::kNew:
        break;
    }
    const int32_t z = s_.LandingHeight(x, y, d.l, d.w);
    if (z + d.h > bin_.h) return true;
    const Box3 b{x, y, z, d.l, d.w, d.h};
    if (!IsStable(s_, b, item_.density, ws_)) return true;
    Keep(b, orientation);
    return true;
  }

  void Finish() {
    // After interception the reservoir is in replacement order; restore generation order.
    if (out_->feasible_total > out_->n) {
      const int32_t n = out_->n;
      int32_t* ord = out_->order.data();
      // Insertion sort by stream position, moving all columns (n <= capacity, only on overflow).
      for (int32_t i = 1; i < n; ++i)
        for (int32_t j = i; j > 0 && ord[j - 1] > ord[j]; --j) Swap(j - 1, j);
    }
  }

 private:
  void Keep(const Box3& b, int8_t orientation) {
    const int32_t t = out_->feasible_total++;
    int32_t slot;
    if (out_->n < cap_) {
      slot = out_->n++;
    } else {
      const uint64_t j = rng_.Below(static_cast<uint64_t>(t) + 1);
      if (j >= static_cast<uint64_t>(cap_)) return;
      slot = static_cast<int32_t>(j);
    }
    out_->Set(slot, b, orientation, t);
  }
  void Swap(int32_t a, int32_t b) {
    for (auto* v : {&out_->x, &out_->y, &out_->z, &out_->l, &out_->w, &out_->h, &out_->order})
      std::swap((*v)[a], (*v)[b]);
    std::swap(out_->orientation[a], out_->orientation[b]);
  }

  const PackingState& s_;
  const Size3 bin_;
  const Item& item_;
  Workspace& ws_;
  Rng& rng_;
  CandidateSet* out_;
  // The scheme's interception cap: capacity.max_candidates (a set sized for proposals too holds
  // more, and those slots stay free for AdmitPlacement).
  const int32_t cap_;
};

// The fit descriptors (support fraction, gap under the footprint) of candidate i of `out`.
inline void FitDescriptors(const PackingState& s, int32_t i, CandidateSet* out) {
  const float inv_h = 1.0f / static_cast<float>(s.setting().bin.h);
  const int32_t n = s.num_boxes();
  const int32_t *bx = s.box_x(), *by = s.box_y(), *bz = s.box_z();
  const int32_t *bl = s.box_l(), *bw = s.box_w(), *bh = s.box_h();
  const Box3 b = out->placement(i);
  const int64_t area = int64_t{b.l} * b.w;
  out->support[i] =
      b.z == 0 ? 1.0f
               : static_cast<float>(ComputeSupport(s, b).supported_area) / static_cast<float>(area);
  // Empty volume of the prism under the footprint: l * w * z minus the boxes inside it (boxes
  // do not overlap, so the sum is exact).
  int64_t filled = 0;
  for (int32_t j = 0; j < n; ++j) {
    const int32_t top = std::min(bz[j] + bh[j], b.z);
    if (top <= bz[j]) continue;
    const int64_t a =
        int64_t{OverlapLength(b.x, b.l, bx[j], bl[j])} * OverlapLength(b.y, b.w, by[j], bw[j]);
    filled += a * (top - bz[j]);
  }
  out->gap[i] = static_cast<float>(area * b.z - filled) / static_cast<float>(area) * inv_h;
}

// Sorted distinct values of v[0..n).
int32_t SortUnique(int32_t* v, int32_t n) {
  std::sort(v, v + n);
  return static_cast<int32_t>(std::unique(v, v + n) - v);
}

}  // namespace

Status GenerateCandidates(const PackingState& s, const Item& item, Workspace& ws, Rng& rng,
                          CandidateSet* out) {
  out->Clear();
  ws.ClearSeen();
  const Setting& st = s.setting();
  const Size3 bin = st.bin;
  const Orientations ors = DistinctOrientations(item.size, st.orientation_count);
  CandidateSink sink(s, item, ws, rng, out);
  bool ok = true;
  const int32_t n = s.num_boxes();
  const int32_t *bx = s.box_x(), *by = s.box_y(), *bz = s.box_z();
  const int32_t *bl = s.box_l(), *bw = s.box_w(), *bh = s.box_h();
  int32_t* cx = ws.coord_x.data();
  int32_t* cy = ws.coord_y.data();

  switch (st.scheme) {
    case CandidateScheme::kEms:
      for (int u = 0; u < ors.count && ok; ++u) {
        const Size3 d = ors.size[u];
        for (int32_t e = 0; e < s.num_ems() && ok; ++e) {
          const Box3 m = s.ems(e);
          if (m.l < d.l || m.w < d.w || m.h < d.h) continue;
          ok = sink.Offer(m.x, m.y, u, d, ors.id[u]) &&
               sink.Offer(m.x2() - d.l, m.y, u, d, ors.id[u]) &&
               sink.Offer(m.x, m.y2() - d.w, u, d, ors.id[u]) &&
               sink.Offer(m.x2() - d.l, m.y2() - d.w, u, d, ors.id[u]);
        }
      }
      break;
    case CandidateScheme::kCp: {
      // Corner points: the item's front-left corner at (x, y) with x in {0} U {right faces} and
      // y in {0} U {back faces}.
      int32_t nx = 0, ny = 0;
      cx[nx++] = 0;
      cy[ny++] = 0;
      for (int32_t i = 0; i < n; ++i) {
        cx[nx++] = bx[i] + bl[i];
        cy[ny++] = by[i] + bw[i];
      }
      nx = SortUnique(cx, nx);
      ny = SortUnique(cy, ny);
      for (int u = 0; u < ors.count && ok; ++u)
        for (int32_t a = 0; a < nx && ok; ++a)
          for (int32_t c = 0; c < ny && ok; ++c)
            ok = sink.Offer(cx[a], cy[c], u, ors.size[u], ors.id[u]);
      break;
    }
    case CandidateScheme::kEv: {
      // Event points: every combination of box-face and wall coordinates, with the item aligned
      // to the point by any of its four bottom corners.
      int32_t nx = 0, ny = 0;
      cx[nx++] = 0;
      cx[nx++] = bin.l;
      cy[ny++] = 0;
      cy[ny++] = bin.w;
      for (int32_t i = 0; i < n; ++i) {
        cx[nx++] = bx[i];
        cx[nx++] = bx[i] + bl[i];
        cy[ny++] = by[i];
        cy[ny++] = by[i] + bw[i];
      }
      nx = SortUnique(cx, nx);
      ny = SortUnique(cy, ny);
      for (int u = 0; u < ors.count && ok; ++u) {
        const Size3 d = ors.size[u];
        for (int32_t a = 0; a < nx && ok; ++a)
          for (int32_t c = 0; c < ny && ok; ++c)
            ok = sink.Offer(cx[a], cy[c], u, d, ors.id[u]) &&
                 sink.Offer(cx[a] - d.l, cy[c], u, d, ors.id[u]) &&
                 sink.Offer(cx[a], cy[c] - d.w, u, d, ors.id[u]) &&
                 sink.Offer(cx[a] - d.l, cy[c] - d.w, u, d, ors.id[u]);
      }
      break;
    }
    case CandidateScheme::kEp: {
      // Extreme points (Crainic et al. 2008, gravity variant): for each box, the points at its
      // right face (x2, y) and back face (x, y2), and their projections toward y = 0 and x = 0
      // onto the nearest face of a box that spans the point and overlaps the box in z.
      int32_t np = 0;
      cx[np] = 0;
      cy[np++] = 0;
      for (int32_t i = 0; i < n; ++i) {
        const int32_t x2 = bx[i] + bl[i], y2 = by[i] + bw[i], z1 = bz[i], z2 = bz[i] + bh[i];
        int32_t proj_y = 0, proj_x = 0;
        for (int32_t j = 0; j < n; ++j) {
          if (bz[j] >= z2 || bz[j] + bh[j] <= z1) continue;
          if (bx[j] <= x2 && x2 < bx[j] + bl[j] && by[j] + bw[j] <= by[i])
            proj_y = std::max(proj_y, by[j] + bw[j]);
          if (by[j] <= y2 && y2 < by[j] + bw[j] && bx[j] + bl[j] <= bx[i])
            proj_x = std::max(proj_x, bx[j] + bl[j]);
        }
        cx[np] = x2;
        cy[np++] = by[i];
        cx[np] = x2;
        cy[np++] = proj_y;
        cx[np] = bx[i];
        cy[np++] = y2;
        cx[np] = proj_x;
        cy[np++] = y2;
      }
      for (int u = 0; u < ors.count && ok; ++u)
        for (int32_t p = 0; p < np && ok; ++p)
          ok = sink.Offer(cx[p], cy[p], u, ors.size[u], ors.id[u]);
      break;
    }
    case CandidateScheme::kFc: {
      // Full range: every grid position at the setting's stride, plus the flush-right/back
      // positions. Reference range: x in [0, L - l), y in [0, W - w) at the stride with the item's
      // unrotated l and w for every orientation (the Offer drops the rotated ones that stick out).
      const int32_t step = st.fc_stride;
      const bool reference = st.fc_range == FcRange::kReference;
      auto next = [step, reference](int32_t v, int32_t last) {
        if (reference) return v + step;
        return v == last ? last + 1 : std::min(v + step, last);
      };
      for (int u = 0; u < ors.count && ok; ++u) {
        const Size3 d = ors.size[u];
        const int32_t last_x = FcGridEnd(st.fc_range, bin.l, d.l, item.size.l) - 1;
        const int32_t last_y = FcGridEnd(st.fc_range, bin.w, d.w, item.size.w) - 1;
        for (int32_t x = 0; x <= last_x && ok; x = next(x, last_x))
          for (int32_t y = 0; y <= last_y && ok; y = next(y, last_y))
            ok = sink.Offer(x, y, u, d, ors.id[u]);
      }
      break;
    }
    case CandidateScheme::kNone:  // no scheme leaves: explicit placements only (AdmitPlacement)
      break;
  }
  if (!ok)
    return CapacityExceeded("setting '" + st.name + "': more than " +
                            std::to_string(st.capacity.max_anchors) +
                            " candidate anchors in one step; raise capacity.max_anchors");
  sink.Finish();
  std::fill(out->source.begin(), out->source.begin() + out->n,
            static_cast<uint8_t>(CandidateSource::kScheme));
  // Fit descriptors of the kept candidates only (after interception).
  for (int32_t i = 0; i < out->n; ++i) FitDescriptors(s, i, out);
  return Status::Ok();
}

const char* ToString(AdmitResult r) {
  switch (r) {
    case AdmitResult::kAdmitted:
      return "admitted";
    case AdmitResult::kBadOrientation:
      return "not the item in an allowed orientation";
    case AdmitResult::kOutsideBin:
      return "footprint outside the bin";
    case AdmitResult::kNotLanded:
      return "not at the landing height";
    case AdmitResult::kTooHigh:
      return "above the bin";
    case AdmitResult::kUnstable:
      return "unstable";
    case AdmitResult::kDuplicate:
      return "already a candidate";
    case AdmitResult::kFull:
      return "candidate set full";
  }
  return "?";
}

AdmitResult AdmitPlacement(const PackingState& s, const Item& item, const Box3& p, Workspace& ws,
                           CandidateSource source, CandidateSet* out) {
  const Setting& st = s.setting();
  const Size3 placed = p.size();
  int8_t orientation = -1;
  for (int k = 0; k < st.orientation_count && orientation < 0; ++k)
    if (Orient(item.size, k) == placed) orientation = static_cast<int8_t>(k);
  if (orientation < 0) return AdmitResult::kBadOrientation;
  if (p.x < 0 || p.y < 0 || p.x + p.l > st.bin.l || p.y + p.w > st.bin.w)
    return AdmitResult::kOutsideBin;
  if (p.z != s.LandingHeight(p.x, p.y, p.l, p.w)) return AdmitResult::kNotLanded;
  if (p.z + p.h > st.bin.h) return AdmitResult::kTooHigh;
  for (int32_t i = 0; i < out->n; ++i)
    if (out->x[i] == p.x && out->y[i] == p.y && out->l[i] == p.l && out->w[i] == p.w &&
        out->h[i] == p.h)
      return AdmitResult::kDuplicate;
  if (out->n >= out->capacity) return AdmitResult::kFull;
  if (!IsStable(s, p, item.density, ws)) return AdmitResult::kUnstable;
  const int32_t i = out->n++;
  out->Set(i, p, orientation, out->feasible_total++);
  out->source[i] = static_cast<uint8_t>(source);
  FitDescriptors(s, i, out);
  return AdmitResult::kAdmitted;
}

std::vector<Box3> AllFeasiblePlacements(const PackingState& s, const Item& item, Workspace& ws) {
  std::vector<Box3> all;
  const Setting& st = s.setting();
  const Orientations ors = DistinctOrientations(item.size, st.orientation_count);
  for (int u = 0; u < ors.count; ++u) {
    const Size3 d = ors.size[u];
    for (int32_t x = 0; x + d.l <= st.bin.l; ++x)
      for (int32_t y = 0; y + d.w <= st.bin.w; ++y) {
        const int32_t z = s.LandingHeightReference(x, y, d.l, d.w);
        const Box3 b{x, y, z, d.l, d.w, d.h};
        if (z + d.h <= st.bin.h && IsStableReference(s, b, item.density, ws)) all.push_back(b);
      }
  }
  return all;
}

}  // namespace packtree
