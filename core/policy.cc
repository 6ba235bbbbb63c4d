#include "core/policy.h"

namespace packtree {

StatusOr<int32_t> CandidateIndex(const Decision& d, const CandidateSet& c,
                                 const std::string& policy) {
  if (d.candidate >= 0) {
    if (d.candidate >= c.n)
      return OutOfRange("policy " + policy + " chose candidate " + std::to_string(d.candidate) +
                        " of " + std::to_string(c.n));
    return d.candidate;
  }
  for (int32_t i = 0; i < c.n; ++i)
    if (c.placement(i) == d.placement) return i;
  const Box3& p = d.placement;
  return NotFound("policy " + policy + " chose a placement outside the candidates (" +
                  std::to_string(p.x) + "," + std::to_string(p.y) + "," + std::to_string(p.z) +
                  " size " + std::to_string(p.l) + "x" + std::to_string(p.w) + "x" +
                  std::to_string(p.h) + ")");
}

}  // namespace packtree
