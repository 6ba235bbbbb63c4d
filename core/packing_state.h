// PackingState: one episode's packed bin, in fixed-capacity struct-of-arrays sized once from the
// Setting. Nothing allocates after construction; exceeding a capacity returns kCapacityExceeded.
//
// It holds the placed boxes, a height map (bins with at most kMaxHeightMapCells columns), the
// empty maximal spaces (EMS) of the packing configuration tree, and the support graph with the
// loads the pct-massflow rule passes down. Candidate generation lives in core/candidates.h and the
// stability rules in core/stability.h; both read this state.
#pragma once

#include <cstdint>
#include <vector>

#include "core/geometry.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree {

class Workspace;

inline constexpr int64_t kMaxHeightMapCells = 1 << 16;

class PackingState {
 public:
  explicit PackingState(const Setting& setting);  // keeps a pointer: `setting` must outlive it
  explicit PackingState(const Setting&& setting) = delete;  // a temporary would dangle

  const Setting& setting() const { return *setting_; }
  void Reset();

  // ---- placed boxes (n_boxes) ----
  int32_t num_boxes() const { return n_boxes_; }
  Box3 box(int32_t i) const { return {bx_[i], by_[i], bz_[i], bl_[i], bw_[i], bh_[i]}; }
  float density(int32_t i) const { return density_[i]; }
  int64_t packed_volume() const { return packed_volume_; }
  double Utilization() const { return static_cast<double>(packed_volume_) / setting_->BinVolume(); }
  const int32_t* box_x() const { return bx_.data(); }
  const int32_t* box_y() const { return by_.data(); }
  const int32_t* box_z() const { return bz_.data(); }
  const int32_t* box_l() const { return bl_.data(); }
  const int32_t* box_w() const { return bw_.data(); }
  const int32_t* box_h() const { return bh_.data(); }
  const float* box_density() const { return density_.data(); }

  // ---- height map ((bin.l x bin.w), x-major, int16), for bins of at most kMaxHeightMapCells
  // columns and less than 2^15 units tall ----
  bool has_height_map() const { return !height_map_.empty(); }
  int32_t HeightAt(int32_t x, int32_t y) const;  // top surface at unit column (x, y)

  // Landing height of a footprint (x, y, l, w) dropped from above: the highest top of the placed
  // boxes under it (0 on the empty floor). The fast path picks the height map or the box list,
  // whichever is cheaper; LandingHeightReference scans the boxes.
  int32_t LandingHeight(int32_t x, int32_t y, int32_t l, int32_t w) const;
  int32_t LandingHeightReference(int32_t x, int32_t y, int32_t l, int32_t w) const;

  // ---- empty maximal spaces (n_ems), corners (x1, y1, z1) - (x2, y2, z2) ----
  int32_t num_ems() const { return n_ems_; }
  Box3 ems(int32_t i) const {
    return {ex1_[i], ey1_[i], ez1_[i], ex2_[i] - ex1_[i], ey2_[i] - ey1_[i], ez2_[i] - ez1_[i]};
  }

  // ---- support graph (pct-massflow) ----
  // Box i rests on the edges [edge_begin(i), edge_begin(i) + edge_count(i)); edge e joins box i to
  // the lower box edge_lower(e) over the contact rectangle edge_rect(e) (z, h unused) and carries
  // the load edge_load_*(e) that box i's stack passes to it (coordinates doubled: 2x).
  int32_t edge_begin(int32_t i) const { return edge_begin_[i]; }
  int32_t edge_count(int32_t i) const { return edge_count_[i]; }
  int32_t num_edges() const { return n_edges_; }
  int32_t edge_lower(int32_t e) const { return edge_lower_[e]; }
  Box3 edge_rect(int32_t e) const { return {erx_[e], ery_[e], 0, erl_[e], erw_[e], 0}; }
  double edge_load_mass(int32_t e) const { return load_m_[e]; }
  double edge_load_x(int32_t e) const { return load_x_[e]; }  // doubled coordinates
  double edge_load_y(int32_t e) const { return load_y_[e]; }
  // Stack of box i: its own mass plus all loads from above; moment in doubled coordinates.
  double stack_mass(int32_t i) const { return stack_m_[i]; }
  double stack_moment_x(int32_t i) const { return stack_mx_[i]; }
  double stack_moment_y(int32_t i) const { return stack_my_[i]; }

  // Places `b` (already at its landing height) with the given density, updating every structure.
  // Checks containment, landing height and non-overlap (kInvalidArgument) and capacities
  // (kCapacityExceeded); stability is the caller's business (see IsStable in core/stability.h),
  // so a replay of a file can place exactly what the file says and report what it finds.
  Status Place(const Box3& b, float density, Workspace& ws);

  // Volume under the footprint of `b` between the current top surface and b.z (S_w, in units^3).
  int64_t WastedVolumeBelow(const Box3& b) const;
  int64_t WastedVolumeBelowReference(const Box3& b) const;

  // Bytes owned by this state (all fixed-capacity arrays), for memory reports.
  int64_t MemoryBytes() const;

 private:
  friend class StabilityAccess;
  Status UpdateEms(const Box3& b);

  const Setting* setting_;
  int32_t n_boxes_ = 0;
  int64_t packed_volume_ = 0;
  std::vector<int32_t> bx_, by_, bz_, bl_, bw_, bh_;  // (max_items)
  std::vector<float> density_;                        // (max_items)
  std::vector<int16_t> height_map_;                   // (bin.l * bin.w) or empty

  int32_t n_ems_ = 0;
  std::vector<int32_t> ex1_, ey1_, ez1_, ex2_, ey2_, ez2_;  // (max_ems)
  std::vector<uint8_t> ems_drop_;                           // (max_ems) scratch of UpdateEms

  int32_t n_edges_ = 0;
  std::vector<int32_t> edge_begin_, edge_count_;             // (max_items)
  std::vector<int32_t> edge_lower_, erx_, ery_, erl_, erw_;  // (max_items * 8 edges)
  std::vector<double> load_m_, load_x_, load_y_;             // (edges)
  std::vector<double> stack_m_, stack_mx_, stack_my_;        // (max_items)
};

}  // namespace packtree
