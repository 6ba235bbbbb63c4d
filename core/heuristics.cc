#include "core/heuristics.h"

#include <algorithm>
#include <array>
#include <climits>
#include <tuple>

#include "core/stability.h"
#include "core/workspace.h"

namespace packtree {

namespace {

// ---------------------------------------------------------------------------------------------
// Policies that rank env.candidates() directly.

class RandomPolicy final : public Policy {
 public:
  std::string name() const override { return "random"; }
  Decision Decide(const Environment& env, Rng& rng) override {
    return {static_cast<int32_t>(rng.Below(env.candidates().n)), {}};
  }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<RandomPolicy>(*this); }
};

// Lowest (z, x, y), ties to the lowest index: first-fit, and the fallback of every search policy.
int32_t FirstFitIndex(const CandidateSet& c) {
  int32_t best = 0;
  for (int32_t i = 1; i < c.n; ++i)
    if (std::tie(c.z[i], c.x[i], c.y[i]) < std::tie(c.z[best], c.x[best], c.y[best])) best = i;
  return best;
}

class FirstFitPolicy final : public Policy {
 public:
  std::string name() const override { return "first-fit"; }
  Decision Decide(const Environment& env, Rng&) override {
    return {FirstFitIndex(env.candidates()), {}};
  }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<FirstFitPolicy>(*this); }
};

// Extreme points come from the EP scheme; the lowest point wins, then the smallest x + y, then x,
// then the lowest candidate index.
class BestFitEpPolicy final : public Policy {
 public:
  std::string name() const override { return "bestfit-ep"; }
  Decision Decide(const Environment& env, Rng&) override {
    const CandidateSet& c = env.candidates();
    int32_t best = 0;
    auto key = [&c](int32_t i) { return std::make_tuple(c.z[i], c.x[i] + c.y[i], c.x[i]); };
    for (int32_t i = 1; i < c.n; ++i)
      if (key(i) < key(best)) best = i;
    return {best, {}};
  }
  std::unique_ptr<Policy> Clone() const override {
    return std::make_unique<BestFitEpPolicy>(*this);
  }
};

// ---------------------------------------------------------------------------------------------
// Policies that search their own positions.

// Lexicographic key, smaller is better; every generator puts its generation order last so that
// keys are unique and the choice is deterministic.
using Key = std::array<int64_t, 5>;

struct Candidate {
  Key key;
  Box3 box;
  bool exact = true;      // false: key is a lower bound that Refine() replaces by the exact key
  bool fallback = false;  // outside the rule's own search (a fallback phase of the generator)
};

// Placement of an item of size d at corner k (0 front-left, 1 front-right, 2 back-left, 3
// back-right) of the footprint of EMS m.
inline void CornerXY(const Box3& m, const Size3& d, int k, int32_t* x, int32_t* y) {
  *x = (k & 1) ? m.x2() - d.l : m.x;
  *y = (k & 2) ? m.y2() - d.w : m.y;
}

inline bool Fits(const Box3& m, const Size3& d) { return m.l >= d.l && m.w >= d.w && m.h >= d.h; }

// Smallest gap between an item face and the matching EMS face.
inline int64_t MinMargin(const Box3& m, const Size3& d) {
  return std::min({m.l - d.l, m.w - d.w, m.h - d.h});
}

class SearchPolicy : public Policy {
 public:
  explicit SearchPolicy(const Setting& setting) : setting_(setting), ws_(setting) {
    cands_.reserve(1024);
  }

  Decision Decide(const Environment& env, Rng&) final {
    const PackingState& state = env.state();
    const Item& item = env.current_item();
    cands_.clear();
    Generate(state, item);
    // Best first with lazy stability: heapify once, pop until a stable one. A candidate whose
    // key is only a lower bound is refined when it reaches the top and pushed back, so the first
    // exact key popped is the best exact key (the bound never exceeds the exact key).
    auto worse = [](const Candidate& a, const Candidate& b) { return a.key > b.key; };
    auto end = cands_.end();
    std::make_heap(cands_.begin(), end, worse);
    while (end != cands_.begin()) {
      std::pop_heap(cands_.begin(), end, worse);
      Candidate& c = *(end - 1);
      if (!c.exact) {
        Refine(state, c);
        c.exact = true;
        std::push_heap(cands_.begin(), end, worse);
        continue;
      }
      --end;
      if (IsStable(state, c.box, item.density, ws_)) return {-1, c.box, c.fallback};
    }
    return {FirstFitIndex(env.candidates()), {}, true};
  }

 protected:
  // Appends the geometric candidates (in the bin, at their landing height) with their keys.
  virtual void Generate(const PackingState& state, const Item& item) = 0;
  // Replaces the lower-bound key of a candidate added with exact = false by its exact key.
  virtual void Refine(const PackingState& state, Candidate& c) {}

  // Drops d at (x, y); adds it when it lies in the bin. Returns the placement's z (or -1).
  // `fallback`: the candidate belongs to a fallback phase, outside the rule's own search.
  int32_t AddDropped(const PackingState& state, int32_t x, int32_t y, const Size3& d, Key key,
                     bool fallback = false) {
    const Size3 bin = setting_.bin;
    if (x < 0 || y < 0 || x + d.l > bin.l || y + d.w > bin.w) return -1;
    const int32_t z = state.LandingHeight(x, y, d.l, d.w);
    if (z + d.h > bin.h) return -1;
    cands_.push_back({key, {x, y, z, d.l, d.w, d.h}, true, fallback});
    return z;
  }

  // Front-left corner rank of each EMS in deep-bottom-left order (z, y, x), ties by index.
  void RankEmsDeepBottomLeft(const PackingState& state) {
    const int32_t n = state.num_ems();
    order_.resize(n);
    rank_.resize(n);
    for (int32_t i = 0; i < n; ++i) order_[i] = i;
    std::sort(order_.begin(), order_.end(), [&state](int32_t a, int32_t b) {
      const Box3 ea = state.ems(a), eb = state.ems(b);
      return std::tie(ea.z, ea.y, ea.x, a) < std::tie(eb.z, eb.y, eb.x, b);
    });
    for (int32_t r = 0; r < n; ++r) rank_[order_[r]] = r;
  }

  const Setting setting_;
  Workspace ws_;
  std::vector<Candidate> cands_;
  std::vector<int32_t> order_, rank_;  // (n_ems) scratch of RankEmsDeepBottomLeft
};

// ---- grid heuristics -------------------------------------------------------------------------

class GridPolicy : public SearchPolicy {
 public:
  explicit GridPolicy(const Setting& s)
      : SearchPolicy(s),
        cells_(int64_t{s.bin.l} * s.bin.w),
        hm_(cells_),
        landing_(cells_),
        scratch_(cells_),
        deque_(std::max(s.bin.l, s.bin.w)) {}

 protected:
  void LoadHeightMap(const PackingState& state) {
    const int32_t L = setting_.bin.l, W = setting_.bin.w;
    for (int32_t x = 0; x < L; ++x)
      for (int32_t y = 0; y < W; ++y) hm_[int64_t{x} * W + y] = state.HeightAt(x, y);
  }
  // Exclusive ends of the x and y loops for the oriented size d of `item` (Setting::fc_range).
  int32_t EndX(const Size3& d, const Item& item) const {
    return FcGridEnd(setting_.fc_range, setting_.bin.l, d.l, item.size.l);
  }
  int32_t EndY(const Size3& d, const Item& item) const {
    return FcGridEnd(setting_.fc_range, setting_.bin.w, d.w, item.size.w);
  }
  // landing_[x * (W - d.w + 1) + y] = landing height of d's footprint at (x, y).
  void LandingHeights(const Size3& d) {
    SlidingWindowMax2D(setting_.bin.l, setting_.bin.w, hm_.data(), d.l, d.w, landing_.data(),
                       scratch_.data(), deque_.data());
  }

  int64_t cells_;
  std::vector<int32_t> hm_;       // (L x W) height map, x-major
  std::vector<int32_t> landing_;  // ((L - l + 1) x (W - w + 1))
  std::vector<int32_t> scratch_;  // (L x W)
  std::vector<int32_t> deque_;    // (max(L, W))
};

// Deepest-bottom-left: every grid position and orientation (or the reference's range, see
// EndX), minimize (z, x + y); ties in the reference's loop order (x, y, orientation).
class DblPolicy final : public GridPolicy {
 public:
  using GridPolicy::GridPolicy;
  std::string name() const override { return "dbl"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<DblPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const Size3 bin = setting_.bin;
    LoadHeightMap(state);
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    for (int u = 0; u < ors.count; ++u) {
      const Size3 d = ors.size[u];
      if (d.l > bin.l || d.w > bin.w || d.h > bin.h) continue;
      LandingHeights(d);
      const int32_t oc = bin.w - d.w + 1;
      const int32_t end_x = EndX(d, item), end_y = EndY(d, item);
      for (int32_t x = 0; x < end_x; ++x)
        for (int32_t y = 0; y < end_y; ++y) {
          const int32_t z = landing_[int64_t{x} * oc + y];
          if (z + d.h > bin.h) continue;
          cands_.push_back({{z, x + y, x, y, u}, {x, y, z, d.l, d.w, d.h}});
        }
    }
  }
};

// Height-map minimization: minimize (sum of the height map after placing, x + y); ties (x, y,
// orientation). The sum after placing is the sum before + l * w * (z + h) - the sum under the
// footprint, read from 2D prefix sums.
class HmPolicy final : public GridPolicy {
 public:
  explicit HmPolicy(const Setting& s)
      : GridPolicy(s), prefix_(int64_t{s.bin.l + 1} * (s.bin.w + 1)) {}
  std::string name() const override { return "hm"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<HmPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const Size3 bin = setting_.bin;
    LoadHeightMap(state);
    const int32_t pw = bin.w + 1;
    int64_t* p = prefix_.data();  // p[x * pw + y] = sum of hm over [0, x) x [0, y)
    std::fill_n(p, pw, 0);
    for (int32_t x = 1; x <= bin.l; ++x) {
      p[int64_t{x} * pw] = 0;
      for (int32_t y = 1; y <= bin.w; ++y)
        p[int64_t{x} * pw + y] = hm_[int64_t{x - 1} * bin.w + y - 1] + p[int64_t{x - 1} * pw + y] +
                                 p[int64_t{x} * pw + y - 1] - p[int64_t{x - 1} * pw + y - 1];
    }
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    for (int u = 0; u < ors.count; ++u) {
      const Size3 d = ors.size[u];
      if (d.l > bin.l || d.w > bin.w || d.h > bin.h) continue;
      LandingHeights(d);
      const int32_t oc = bin.w - d.w + 1;
      const int64_t area = int64_t{d.l} * d.w;
      const int32_t end_x = EndX(d, item), end_y = EndY(d, item);
      for (int32_t x = 0; x < end_x; ++x)
        for (int32_t y = 0; y < end_y; ++y) {
          const int32_t z = landing_[int64_t{x} * oc + y];
          if (z + d.h > bin.h) continue;
          const int64_t under = p[int64_t{x + d.l} * pw + y + d.w] - p[int64_t{x} * pw + y + d.w] -
                                p[int64_t{x + d.l} * pw + y] + p[int64_t{x} * pw + y];
          const int64_t increase = area * (z + d.h) - under;
          cands_.push_back({{increase, x + y, x, y, u}, {x, y, z, d.l, d.w, d.h}});
        }
    }
  }
  std::vector<int64_t> prefix_;  // ((L + 1) x (W + 1))
};

// Maximize accessible convex space: the 4 bottom corners of every EMS the item fits; score = sum
// over the levels q in [0, H) of the largest rectangle of cells with height <= q after placing.
// Only levels in [min height under the footprint, z + h) change, so the score is the base score
// minus the loss over those levels. Ties: generation order (EMS index, orientation, corner);
// repeated placements keep their first occurrence.
class MacsPolicy final : public GridPolicy {
 public:
  explicit MacsPolicy(const Setting& s)
      : GridPolicy(s),
        base_(s.bin.h),
        base_rect_(s.bin.h),
        hist_(s.bin.w + 1),
        stack_(s.bin.w + 1) {}
  std::string name() const override { return "macs"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<MacsPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const Size3 bin = setting_.bin;
    LoadHeightMap(state);
    const Box3 none{};
    for (int32_t q = 0; q < bin.h; ++q)
      base_[q] = LargestAccessibleRectangle(bin.l, bin.w, hm_.data(), q, none, hist_.data(),
                                            stack_.data(), &base_rect_[q]);
    ws_.ClearSeen();
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    int64_t order = 0;
    for (int32_t e = 0; e < state.num_ems(); ++e) {
      const Box3 m = state.ems(e);
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        if (!Fits(m, d)) continue;
        for (int k = 0; k < 4; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          const uint64_t seen_key = uint64_t(x) | (uint64_t(y) << 24) | (uint64_t(u) << 48);
          if (ws_.InsertSeen(seen_key) != Workspace::Seen::kNew) continue;
          const int32_t z = AddDropped(state, x, y, d, {});
          if (z < 0) continue;
          const Box3 b{x, y, z, d.l, d.w, d.h};
          int32_t lowest = INT32_MAX;
          for (int32_t a = b.x; a < b.x2(); ++a)
            for (int32_t c = b.y; c < b.y2(); ++c)
              lowest = std::min(lowest, hm_[int64_t{a} * bin.w + c]);
          int64_t loss = 0;
          for (int32_t q = lowest; q < b.z2(); ++q) {
            // Blocking cells only shrinks the largest rectangle; when one largest rectangle
            // avoids the footprint, the level keeps its area.
            if (!FootprintsOverlap(base_rect_[q], b)) continue;
            loss += base_[q] - LargestAccessibleRectangle(bin.l, bin.w, hm_.data(), q, b,
                                                          hist_.data(), stack_.data());
          }
          cands_.back().key = {loss, order++, 0, 0, 0};
        }
      }
    }
  }
  std::vector<int64_t> base_;          // (H) largest accessible rectangle per level before placing
  std::vector<Box3> base_rect_;        // (H) where one such rectangle lies
  std::vector<int32_t> hist_, stack_;  // (W + 1)
};

// ---- EMS heuristics --------------------------------------------------------------------------

// Least surface area: minimize the surface area of the bounding box of the pile after placing
// (half of it: l w + w h + h l), then the tightest fit in the EMS (smallest MinMargin), then
// generation order (EMS index, orientation, corner).
//   reference = false (`lsah`, the rule as Hu et al. 2017 state it): the 4 bottom corners of every
//     EMS the item fits; the box's height is the pile's top after placing.
//   reference = true (`lsah-ref`, the PCT repository's LASH): the EMS's front-left corner only;
//     the box's height is the new item's top (landing height + h) even when the pile is higher,
//     so of two placements with the same footprint box the lower one wins. The reference starts
//     its search at the bin's own half surface with a strict `<`, so a placement whose box is
//     the whole bin (the pile spans the floor and the item touches the ceiling) is outside its
//     search: here such candidates are fallback candidates (`packtree eval --end-on-fallback`
//     ends the episode there, as the reference does).
class LsahPolicy final : public SearchPolicy {
 public:
  LsahPolicy(const Setting& s, bool reference) : SearchPolicy(s), reference_(reference) {}
  std::string name() const override { return reference_ ? "lsah-ref" : "lsah"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<LsahPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    int32_t x1 = INT32_MAX, y1 = INT32_MAX, x2 = INT32_MIN, y2 = INT32_MIN, z2 = 0;
    for (int32_t i = 0; i < state.num_boxes(); ++i) {
      const Box3 b = state.box(i);
      x1 = std::min(x1, b.x);
      y1 = std::min(y1, b.y);
      x2 = std::max(x2, b.x2());
      y2 = std::max(y2, b.y2());
      z2 = std::max(z2, b.z2());
    }
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    const Size3 bin = setting_.bin;
    const int64_t bin_half_surface =
        int64_t{bin.l} * bin.w + int64_t{bin.w} * bin.h + int64_t{bin.h} * bin.l;
    const int corners = reference_ ? 1 : 4;
    int64_t order = 0;
    for (int32_t e = 0; e < state.num_ems(); ++e) {
      const Box3 m = state.ems(e);
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        if (!Fits(m, d)) continue;
        for (int k = 0; k < corners; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          const int32_t z = AddDropped(state, x, y, d, {});
          if (z < 0) continue;
          const int64_t bl = std::max(x2, x + d.l) - std::min(x1, x);
          const int64_t bw = std::max(y2, y + d.w) - std::min(y1, y);
          const int64_t bh = reference_ ? z + d.h : std::max(z2, z + d.h);
          const int64_t area = bl * bw + bw * bh + bh * bl;
          cands_.back().key = {area, MinMargin(m, d), order++, 0, 0};
          cands_.back().fallback = reference_ && area >= bin_half_surface;
        }
      }
    }
  }
  bool reference_;
};

// Online BPH (Ha et al. 2017). EMS in deep-bottom-left order of their front-left-bottom corner.
//   first_fit = true (the PCT reference): the item at the EMS's front-left corner in the first
//     orientation that is feasible there, with no check that the EMS holds it.
//   first_fit = false (the paper): in the first EMS that holds the item feasibly at its
//     front-left corner, the orientation with the smallest MinMargin, ties by orientation id.
// Fallback phase (so the search space covers the EMS scheme): the other three corners of every
// fitting EMS, in the same order.
class OnlineBphPolicy final : public SearchPolicy {
 public:
  OnlineBphPolicy(const Setting& s, bool first_fit) : SearchPolicy(s), first_fit_(first_fit) {}
  std::string name() const override { return first_fit_ ? "onlinebph-first" : "onlinebph"; }
  std::unique_ptr<Policy> Clone() const override {
    return std::make_unique<OnlineBphPolicy>(*this);
  }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    RankEmsDeepBottomLeft(state);
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    for (int32_t e = 0; e < state.num_ems(); ++e) {
      const Box3 m = state.ems(e);
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        const bool fits = Fits(m, d);
        const int64_t margin = first_fit_ ? 0 : MinMargin(m, d);
        if (fits || first_fit_) AddDropped(state, m.x, m.y, d, {0, rank_[e], margin, u, 0});
        if (!fits) continue;
        for (int k = 1; k < 4; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          AddDropped(state, x, y, d, {1, rank_[e], margin, u, k}, /*fallback=*/true);
        }
      }
    }
  }
  bool first_fit_;
};

// Number of item types of the setting's item source that fit an EMS in orientation 0 (the
// reference counts its item_set that way): the product over the axes of the sizes s in
// [side_min, side_max] with s <= the EMS side (on the side_step grid; heights in multiples of
// height_step when set).
class ItemTypeCounter {
 public:
  explicit ItemTypeCounter(const ItemSourceSpec& spec) : spec_(spec) {
    total_ = Count(spec.side_max, 0) * Count(spec.side_max, 0) * Count(spec.side_max, 1);
  }
  int64_t FittingTypes(const Box3& m) const {
    return Count(m.l, 0) * Count(m.w, 0) * Count(m.h, 1);
  }
  int64_t total() const { return total_; }
  // Volume + fitting types + 10 if every type fits: the reference's eval_ems.
  int64_t EmsScore(const Box3& m) const {
    const int64_t fit = FittingTypes(m);
    return m.Volume() + fit + (fit == total_ ? 10 : 0);
  }

 private:
  int64_t Count(int32_t side, int axis) const {
    const int32_t hi = std::min(side, spec_.side_max);
    if (hi < spec_.side_min) return 0;
    const int32_t step = axis == 1 ? spec_.height_step : 0;
    if (step <= 0) return (hi - spec_.side_min) / spec_.side_step + 1;
    const int32_t first = (spec_.side_min + step - 1) / step * step;
    return hi < first ? 0 : (hi - first) / step + 1;
  }
  ItemSourceSpec spec_;
  int64_t total_ = 0;
};

// Boundary rule, PCT reference port: the front-left corner of every EMS the item fits, maximize
// the EMS's score (volume + types that fit + 10 if all fit); ties in (EMS index, orientation).
// Fallback phase: the other three corners, same score.
class BrPolicy final : public SearchPolicy {
 public:
  explicit BrPolicy(const Setting& s) : SearchPolicy(s), types_(s.items) {}
  std::string name() const override { return "br"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<BrPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    for (int32_t e = 0; e < state.num_ems(); ++e) {
      const Box3 m = state.ems(e);
      const int64_t score = types_.EmsScore(m);
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        if (!Fits(m, d)) continue;
        for (int k = 0; k < 4; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          AddDropped(state, x, y, d, {k == 0 ? 0 : 1, -score, e, u, k}, /*fallback=*/k != 0);
        }
      }
    }
  }
  ItemTypeCounter types_;
};

// Boundary rule over the spare cuboids: the 4 bottom corners of every fitting EMS; maximize the sum
// of EmsScore over the EMS set the state would hold after placing (the update of
// PackingState::UpdateEms: every EMS the item meets is replaced by its left, right, front, back
// and top remainders, remainders thinner than the smallest item side are dropped and so are
// remainders inscribed in another EMS). Ties: generation order; repeated placements keep the first.
class BrPaperPolicy final : public SearchPolicy {
 public:
  explicit BrPaperPolicy(const Setting& s) : SearchPolicy(s), types_(s.items) {}
  std::string name() const override { return "br-paper"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<BrPaperPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const int32_t n = state.num_ems();
    ems_.resize(n);
    score_.resize(n);
    hit_.resize(n);
    total_ = 0;
    for (int32_t e = 0; e < n; ++e) {
      ems_[e] = state.ems(e);
      score_[e] = types_.EmsScore(ems_[e]);
      total_ += score_[e];
    }
    ws_.ClearSeen();
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    int64_t order = 0;
    for (int32_t e = 0; e < n; ++e) {
      const Box3 m = ems_[e];
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        if (!Fits(m, d)) continue;
        for (int k = 0; k < 4; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          const uint64_t seen_key = uint64_t(x) | (uint64_t(y) << 24) | (uint64_t(u) << 48);
          if (ws_.InsertSeen(seen_key) != Workspace::Seen::kNew) continue;
          const int32_t z = AddDropped(state, x, y, d, {});
          if (z < 0) continue;
          // Bound first (every remainder counted); the exact score only for contenders.
          Candidate& c = cands_.back();
          c.key = {-ScoreAfter(total_, c.box, /*exact=*/false), order++, 0, 0, 0};
          c.exact = false;
        }
      }
    }
  }

  void Refine(const PackingState&, Candidate& c) override {
    c.key[0] = -ScoreAfter(total_, c.box, /*exact=*/true);
  }

  // Sum of EmsScore over the EMS set after placing b; with exact = false, an upper bound that
  // keeps every remainder (no inscribed-remainder elimination).
  int64_t ScoreAfter(int64_t total, const Box3& b, bool exact) {
    const int32_t n = static_cast<int32_t>(ems_.size());
    const int32_t min_side = setting_.MinItemSide();
    pieces_.clear();
    for (int32_t e = 0; e < n; ++e) {
      const Box3& m = ems_[e];
      hit_[e] = BoxesOverlap(m, b);
      if (!hit_[e]) continue;
      total -= score_[e];
      const int32_t ix1 = std::max(m.x, b.x), iy1 = std::max(m.y, b.y);
      const int32_t ix2 = std::min(m.x2(), b.x2()), iy2 = std::min(m.y2(), b.y2());
      const int32_t iz2 = std::min(m.z2(), b.z2());
      const Box3 cut[5] = {{m.x, m.y, m.z, ix1 - m.x, m.w, m.h},
                           {ix2, m.y, m.z, m.x2() - ix2, m.w, m.h},
                           {m.x, m.y, m.z, m.l, iy1 - m.y, m.h},
                           {m.x, iy2, m.z, m.l, m.y2() - iy2, m.h},
                           {m.x, m.y, iz2, m.l, m.w, m.z2() - iz2}};
      for (const Box3& p : cut)
        if (p.l >= min_side && p.w >= min_side && p.h >= min_side) pieces_.push_back(p);
    }
    auto inside = [](const Box3& a, const Box3& c) {
      return a.x >= c.x && a.y >= c.y && a.z >= c.z && a.x2() <= c.x2() && a.y2() <= c.y2() &&
             a.z2() <= c.z2();
    };
    const int32_t np = static_cast<int32_t>(pieces_.size());
    for (int32_t k = 0; k < np; ++k) {
      const Box3& a = pieces_[k];
      if (!exact) {
        total += types_.EmsScore(a);
        continue;
      }
      bool drop = false;
      for (int32_t c = 0; c < n && !drop; ++c) drop = !hit_[c] && inside(a, ems_[c]);
      for (int32_t q = 0; q < np && !drop; ++q)
        if (q != k && inside(a, pieces_[q])) drop = !inside(pieces_[q], a) || q < k;
      if (!drop) total += types_.EmsScore(a);
    }
    return total;
  }

  ItemTypeCounter types_;
  int64_t total_ = 0;               // sum of EmsScore over the current EMS set
  std::vector<Box3> ems_, pieces_;  // (n_ems), (5 x hit EMS)
  std::vector<int64_t> score_;      // (n_ems)
  std::vector<uint8_t> hit_;        // (n_ems)
};

// Best match first: the 4 bottom corners of every fitting EMS; the smallest MinMargin, then the
// lowest z, then y, then x, then generation order.
class BmfPolicy final : public SearchPolicy {
 public:
  using SearchPolicy::SearchPolicy;
  std::string name() const override { return "bmf"; }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<BmfPolicy>(*this); }

 private:
  void Generate(const PackingState& state, const Item& item) override {
    const Orientations ors = DistinctOrientations(item.size, setting_.orientation_count);
    int64_t order = 0;
    for (int32_t e = 0; e < state.num_ems(); ++e) {
      const Box3 m = state.ems(e);
      for (int u = 0; u < ors.count; ++u) {
        const Size3 d = ors.size[u];
        if (!Fits(m, d)) continue;
        for (int k = 0; k < 4; ++k) {
          int32_t x, y;
          CornerXY(m, d, k, &x, &y);
          const int32_t z = AddDropped(state, x, y, d, {});
          if (z < 0) continue;
          cands_.back().key = {MinMargin(m, d), z, y, x, order++};
        }
      }
    }
  }
};

const char* const kNames[] = {
    "bestfit-ep", "bmf",  "br",        "br-paper",        "dbl",   "first-fit", "hm", "lsah",
    "lsah-ref",   "macs", "onlinebph", "onlinebph-first", "random"};

}  // namespace

std::vector<std::string> HeuristicNames() { return {std::begin(kNames), std::end(kNames)}; }

bool IsGridHeuristic(const std::string& name) {
  return name == "dbl" || name == "hm" || name == "macs";
}

StatusOr<std::unique_ptr<Policy>> MakeHeuristic(const std::string& name, const Setting& setting) {
  using P = std::unique_ptr<Policy>;
  if (IsGridHeuristic(name) && int64_t{setting.bin.l} * setting.bin.w > kMaxHeightMapCells)
    return InvalidArgument(
        "heuristic '" + name + "' cannot run on setting '" + setting.name +
        "': it searches the height-map grid, and the " + std::to_string(setting.bin.l) + "x" +
        std::to_string(setting.bin.w) + " bin has more than " + std::to_string(kMaxHeightMapCells) +
        " columns (grid heuristics need a discrete setting; lsah, lsah-ref, onlinebph, br, "
        "bestfit-ep and bmf run on continuous ones)");
  if (name == "random") return P(std::make_unique<RandomPolicy>());
  if (name == "first-fit") return P(std::make_unique<FirstFitPolicy>());
  if (name == "bestfit-ep") {
    if (setting.scheme != CandidateScheme::kEp)
      return InvalidArgument("heuristic 'bestfit-ep' ranks extreme points, but setting '" +
                             setting.name + "' uses the " + ToString(setting.scheme) +
                             " candidate scheme (run it with --set scheme=ep)");
    return P(std::make_unique<BestFitEpPolicy>());
  }
  if (name == "dbl") return P(std::make_unique<DblPolicy>(setting));
  if (name == "hm") return P(std::make_unique<HmPolicy>(setting));
  if (name == "macs") return P(std::make_unique<MacsPolicy>(setting));
  if (name == "lsah") return P(std::make_unique<LsahPolicy>(setting, false));
  if (name == "lsah-ref") return P(std::make_unique<LsahPolicy>(setting, true));
  if (name == "onlinebph-first") return P(std::make_unique<OnlineBphPolicy>(setting, true));
  if (name == "onlinebph") return P(std::make_unique<OnlineBphPolicy>(setting, false));
  if (name == "br") return P(std::make_unique<BrPolicy>(setting));
  if (name == "br-paper") return P(std::make_unique<BrPaperPolicy>(setting));
  if (name == "bmf") return P(std::make_unique<BmfPolicy>(setting));
  std::string known;
  for (const auto& n : HeuristicNames()) known += (known.empty() ? "" : ", ") + n;
  return NotFound("unknown heuristic '" + name + "' (known: " + known + ")");
}

}  // namespace packtree
