#include "core/proposal.h"

#include <algorithm>
#include <cmath>

namespace packtree {
namespace {

// Normalised value of `v` units on a side of `side` units.
inline float Norm(int32_t v, int32_t side) {
  return 2.0f * static_cast<float>(v) / static_cast<float>(side) - 1.0f;
}
// Units of the normalised value `v` on a side of `side` units (not rounded).
inline double Units(float v, int32_t side) {
  const double f = std::isfinite(v) ? static_cast<double>(v) : 0.0;
  return (f + 1.0) * 0.5 * side;
}

}  // namespace

void ReserveProposalRoom(int32_t samples, Setting* s) {
  if (samples > 0 && s->capacity.max_proposals == 0) s->capacity.max_proposals = samples;
}

void NormalizePlacement(const Size3& bin, const Box3& p, float* out) {
  out[0] = Norm(p.x, bin.l);
  out[1] = Norm(p.y, bin.w);
  out[2] = Norm(p.z, bin.h);
  out[3] = Norm(p.l, bin.l);
  out[4] = Norm(p.w, bin.w);
  out[5] = Norm(p.h, bin.h);
}

Box3 ProjectProposal(const PackingState& state, const Item& item, const float* sample) {
  const Setting& st = state.setting();
  const Size3& bin = st.bin;
  const Orientations ors = DistinctOrientations(item.size, st.orientation_count);
  const double sl = Units(sample[3], bin.l), sw = Units(sample[4], bin.w),
               sh = Units(sample[5], bin.h);
  int best = 0;
  double best_d = -1;
  for (int u = 0; u < ors.count; ++u) {
    const Size3& d = ors.size[u];
    if (d.l > bin.l || d.w > bin.w || d.h > bin.h) continue;  // this orientation fits no bin
    // Distance in normalised units (each axis scaled by its bin side).
    const double dl = (d.l - sl) / bin.l, dw = (d.w - sw) / bin.w, dh = (d.h - sh) / bin.h;
    const double dist = dl * dl + dw * dw + dh * dh;
    if (best_d < 0 || dist < best_d) {
      best = u;
      best_d = dist;
    }
  }
  const Size3 d = ors.size[best];
  auto corner = [](float v, int32_t side, int32_t extent) {
    const double u = std::round(Units(v, side));
    return static_cast<int32_t>(
        std::clamp(u, 0.0, static_cast<double>(std::max(0, side - extent))));
  };
  const int32_t x = corner(sample[0], bin.l, d.l), y = corner(sample[1], bin.w, d.w);
  return {x, y, state.LandingHeight(x, y, d.l, d.w), d.l, d.w, d.h};
}

}  // namespace packtree
