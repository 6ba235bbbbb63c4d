#include "core/item_source.h"

#include <algorithm>
#include <string>
#include <tuple>

namespace packtree {

namespace {

float DrawDensity(const ItemSourceSpec& spec, Rng& rng) {
  if (spec.density_kind == DensityKind::kConstant) return spec.density;
  // U(0, 1] on a 2^-24 grid, exactly representable in float.
  return static_cast<float>(rng.Below(1u << 24) + 1) * 0x1.0p-24f;
}

int32_t DrawSide(const ItemSourceSpec& spec, Rng& rng) {
  if (spec.side_step <= 1) return static_cast<int32_t>(rng.Uniform(spec.side_min, spec.side_max));
  const int64_t values = (spec.side_max - spec.side_min) / spec.side_step;  // + 1 values
  return spec.side_min + spec.side_step * static_cast<int32_t>(rng.Uniform(0, values));
}

}  // namespace

CutSequence GenerateCut(const Size3& bin, int32_t side_min, int32_t side_max,
                        bool order_by_dependency, Rng& rng) {
  PACKTREE_CHECK(side_min > 0 && side_max >= 2 * side_min - 1);
  PACKTREE_CHECK(bin.l >= side_min && bin.w >= side_min && bin.h >= side_min);
  // Split any box with a side longer than side_max along a random such axis at a uniform
  // position that leaves both parts at least side_min long.
  std::vector<Box3> work{{0, 0, 0, bin.l, bin.w, bin.h}}, done;
  while (!work.empty()) {
    Box3 b = work.back();
    work.pop_back();
    int axes[3], na = 0;
    if (b.l > side_max) axes[na++] = 0;
    if (b.w > side_max) axes[na++] = 1;
    if (b.h > side_max) axes[na++] = 2;
    if (na == 0) {
      done.push_back(b);
      continue;
    }
    const int axis = axes[rng.Below(na)];
    const int32_t len = axis == 0 ? b.l : axis == 1 ? b.w : b.h;
    const int32_t cut = static_cast<int32_t>(rng.Uniform(side_min, len - side_min));
    Box3 a = b, c = b;
    if (axis == 0) {
      a.l = cut;
      c.x += cut;
      c.l -= cut;
    }
    if (axis == 1) {
      a.w = cut;
      c.y += cut;
      c.w -= cut;
    }
    if (axis == 2) {
      a.h = cut;
      c.z += cut;
      c.h -= cut;
    }
    work.push_back(c);
    work.push_back(a);
  }
  CutSequence out;
  if (!order_by_dependency) {
    // CUT-1: by bottom z, pieces with the same bottom z in random order (a shuffle, then a
    // stable sort by z). Not by (z, y, x): that order lets a policy rebuild the cut row by row
    // (a policy trained on it packed 99.5% of such sequences and 59% of the public CUT-1 file,
    // whose ties are not in raster order; docs/settings.md).
    for (size_t i = done.size(); i > 1; --i) std::swap(done[i - 1], done[rng.Below(i)]);
    std::stable_sort(done.begin(), done.end(),
                     [](const Box3& a, const Box3& b) { return a.z < b.z; });
    out.positions = done;
  } else {
    // CUT-2: a random topological order of "rests on" (b rests on a when a's top is b's bottom
    // and their footprints overlap).
    const size_t n = done.size();
    std::vector<int> pending(n, 0);
    std::vector<std::vector<int>> above(n);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j)
        if (done[j].z2() == done[i].z && FootprintsOverlap(done[i], done[j])) {
          ++pending[i];
          above[j].push_back(static_cast<int>(i));
        }
    std::vector<int> ready;
    for (size_t i = 0; i < n; ++i)
      if (pending[i] == 0) ready.push_back(static_cast<int>(i));
    while (!ready.empty()) {
      const size_t pick = rng.Below(ready.size());
      const int i = ready[pick];
      ready[pick] = ready.back();
      ready.pop_back();
      out.positions.push_back(done[i]);
      for (int k : above[i])
        if (--pending[k] == 0) ready.push_back(k);
    }
    PACKTREE_CHECK(out.positions.size() == n);
  }
  for (const Box3& b : out.positions) out.items.push_back({b.size(), 1.0f});
  return out;
}

StatusOr<ItemSequence> GenerateSequence(const Setting& s, uint64_t seed, uint64_t index) {
  PACKTREE_RETURN_IF_ERROR(s.Validate());
  ItemSequence seq;
  PACKTREE_RETURN_IF_ERROR(GenerateSequenceInto(s, seed, index, &seq));
  return seq;
}

Status GenerateSequenceInto(const Setting& s, uint64_t seed, uint64_t index, ItemSequence* out) {
  Rng rng(seed, index);
  const ItemSourceSpec& spec = s.items;
  ItemSequence& seq = *out;
  seq.clear();
  switch (spec.kind) {
    case ItemSourceKind::kUniformSet:
    case ItemSourceKind::kContinuous:
      seq.reserve(spec.sequence_length);
      for (int32_t i = 0; i < spec.sequence_length; ++i) {
        Item it;
        it.size.l = DrawSide(spec, rng);
        it.size.w = DrawSide(spec, rng);
        if (spec.height_step > 0) {
          const int32_t lo = (spec.side_min + spec.height_step - 1) / spec.height_step;
          const int32_t hi = spec.side_max / spec.height_step;
          if (lo > hi)
            return InvalidArgument("setting '" + s.name +
                                   "': no multiple of items.height_step in [side_min, side_max]");
          it.size.h = spec.height_step * static_cast<int32_t>(rng.Uniform(lo, hi));
        } else {
          it.size.h = DrawSide(spec, rng);
        }
        it.density = DrawDensity(spec, rng);
        seq.push_back(it);
      }
      return Status::Ok();
    case ItemSourceKind::kCut1:
    case ItemSourceKind::kCut2: {
      CutSequence cut =
          GenerateCut(s.bin, spec.side_min, spec.side_max, spec.kind == ItemSourceKind::kCut2, rng);
      for (Item& it : cut.items) it.density = DrawDensity(spec, rng);
      seq = std::move(cut.items);
      return Status::Ok();
    }
    case ItemSourceKind::kFile:
      return FailedPrecondition("setting '" + s.name +
                                "' reads its items from a file; use --sequences FILE.csv");
  }
  return InvalidArgument("unknown item source");
}

Status ValidateSequenceForSetting(const Setting& s, const ItemSequence& seq, int64_t seq_id) {
  for (size_t i = 0; i < seq.size(); ++i) {
    const Item& it = seq[i];
    auto where = [&] {
      return (seq_id >= 0 ? "sequence " + std::to_string(seq_id) + " " : std::string()) + "item " +
             std::to_string(i) + " (" + std::to_string(it.size.l) + "x" +
             std::to_string(it.size.w) + "x" + std::to_string(it.size.h) + ")";
    };
    if (it.size.l <= 0 || it.size.w <= 0 || it.size.h <= 0)
      return InvalidArgument(where() + " has a non-positive side");
    if (!(it.density > 0.0f)) return InvalidArgument(where() + " has a non-positive density");
    bool fits = false;
    for (int o = 0; o < s.orientation_count && !fits; ++o) {
      const Size3 d = Orient(it.size, o);
      fits = d.l <= s.bin.l && d.w <= s.bin.w && d.h <= s.bin.h;
    }
    if (!fits)
      return InvalidArgument(where() + " is larger than the bin " + std::to_string(s.bin.l) + "x" +
                             std::to_string(s.bin.w) + "x" + std::to_string(s.bin.h) +
                             " in every allowed orientation");
  }
  return Status::Ok();
}

}  // namespace packtree
