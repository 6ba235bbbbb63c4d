// Integer geometry in bin units. A placement is (x, y, z, l, w, h): the front-left-bottom corner
// and the size as placed (l along x, w along y, h along z). Items fall from above, so z is the
// landing height under the footprint. No floating point, no epsilons.
#pragma once

#include <algorithm>
#include <cstdint>

namespace packtree {

struct Size3 {
  int32_t l = 0, w = 0, h = 0;
  int64_t Volume() const { return int64_t{l} * w * h; }
  bool operator==(const Size3&) const = default;
};

struct Box3 {
  int32_t x = 0, y = 0, z = 0, l = 0, w = 0, h = 0;
  int32_t x2() const { return x + l; }
  int32_t y2() const { return y + w; }
  int32_t z2() const { return z + h; }
  int64_t Volume() const { return int64_t{l} * w * h; }
  Size3 size() const { return {l, w, h}; }
  bool operator==(const Box3&) const = default;
};

// Overlap length of [a, a + la) and [b, b + lb); 0 when disjoint or touching.
inline int32_t OverlapLength(int32_t a, int32_t la, int32_t b, int32_t lb) {
  return std::max<int32_t>(0, std::min(a + la, b + lb) - std::max(a, b));
}

// Area of the intersection of two footprints (x, y, l, w).
inline int64_t FootprintOverlapArea(const Box3& a, const Box3& b) {
  return int64_t{OverlapLength(a.x, a.l, b.x, b.l)} * OverlapLength(a.y, a.w, b.y, b.w);
}

// True when the interiors of the footprints intersect (positive area).
inline bool FootprintsOverlap(const Box3& a, const Box3& b) {
  return a.x < b.x2() && b.x < a.x2() && a.y < b.y2() && b.y < a.y2();
}

// True when the interiors of the boxes intersect (positive volume).
inline bool BoxesOverlap(const Box3& a, const Box3& b) {
  return FootprintsOverlap(a, b) && a.z < b.z2() && b.z < a.z2();
}

// True when `b` lies inside the bin [0, bin.l) x [0, bin.w) x [0, bin.h).
inline bool InsideBin(const Box3& b, const Size3& bin) {
  return b.x >= 0 && b.y >= 0 && b.z >= 0 && b.l > 0 && b.w > 0 && b.h > 0 && b.x2() <= bin.l &&
         b.y2() <= bin.w && b.z2() <= bin.h;
}

// Orientation ids: 0 (l,w,h) 1 (w,l,h) 2 (l,h,w) 3 (w,h,l) 4 (h,l,w) 5 (h,w,l).
// Set 1 allows {0}; set 2 allows {0,1} (yaw 0/90, height kept); set 6 allows all.
inline Size3 Orient(const Size3& s, int orientation) {
  switch (orientation) {
    case 0:
      return {s.l, s.w, s.h};
    case 1:
      return {s.w, s.l, s.h};
    case 2:
      return {s.l, s.h, s.w};
    case 3:
      return {s.w, s.h, s.l};
    case 4:
      return {s.h, s.l, s.w};
    default:
      return {s.h, s.w, s.l};
  }
}

// The distinct oriented sizes of an item among the first `orientation_count` orientations, in
// orientation-id order (a cube has one), each with the first id that gives it.
struct Orientations {
  int count = 0;
  Size3 size[6];
  int8_t id[6];
};
inline Orientations DistinctOrientations(const Size3& s, int orientation_count) {
  Orientations o;
  for (int k = 0; k < orientation_count; ++k) {
    const Size3 v = Orient(s, k);
    bool dup = false;
    for (int j = 0; j < o.count; ++j) dup |= o.size[j] == v;
    if (dup) continue;
    o.size[o.count] = v;
    o.id[o.count] = static_cast<int8_t>(k);
    ++o.count;
  }
  return o;
}

// True when `placed` is the item `s` in one of the first `orientation_count` orientations.
inline bool IsAllowedOrientation(const Size3& s, const Size3& placed, int orientation_count) {
  for (int o = 0; o < orientation_count; ++o)
    if (Orient(s, o) == placed) return true;
  return false;
}

}  // namespace packtree
