// CUT-1 / CUT-2: the generated pieces tile the bin exactly (checked with the independent checker's
// voxels), have sides in [side_min, side_max], come in the documented order, and packed back at
// their cut positions (StepPlacement, stability none) reach exactly 100% utilization. The public
// Zhao et al. 2021 CUT files (no positions) sum to exactly the bin volume per sequence.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include "core/environment.h"
#include "core/formats.h"
#include "core/item_source.h"
#include "core/random.h"
#include "core/setting.h"
#include "tests/core/checker.h"

namespace packtree {
namespace {

struct CutCase {
  Size3 bin;
  int32_t side_min, side_max;
  int cuts;  // how many seeded cuts to check
};

const std::vector<CutCase> kCases = {
    {{10, 10, 10}, 2, 5, 300},      // the Zhao et al. setting
    {{10, 10, 10}, 1, 5, 200},      // the PCT item range
    {{12, 7, 9}, 2, 4, 200},        // unequal sides
    {{5, 5, 5}, 3, 5, 5},           // one piece (GenerateCut needs side_max >= 2 side_min - 1)
    {{64, 64, 64}, 8, 32, 20},      // the largest voxel grid
    {{100, 100, 100}, 10, 50, 10},  // pairwise overlap tests (more than 64^3 voxels)
};

Setting PackBackSetting(const Size3& bin) {
  Setting s;
  s.name = "cut-pack-back";
  s.bin = bin;
  s.orientation_count = 1;
  s.stability = StabilityRule::kNone;
  s.scheme = CandidateScheme::kEms;
  s.items.kind = ItemSourceKind::kCut1;
  s.items.side_min = 1;
  s.items.side_max = std::max({bin.l, bin.w, bin.h});
  s.capacity.max_items = 4096;
  s.capacity.max_ems = 16384;
  return s;
}

std::string Where(const CutCase& c, bool dependency) {
  return std::string(dependency ? "CUT-2" : "CUT-1") + " bin " + std::to_string(c.bin.l) + "x" +
         std::to_string(c.bin.w) + "x" + std::to_string(c.bin.h) + " sides [" +
         std::to_string(c.side_min) + "," + std::to_string(c.side_max) + "]";
}

void CheckCut(const CutCase& c, bool dependency, int seed, int64_t* pieces) {
  Rng rng(seed, dependency ? 2 : 1);
  const CutSequence cut = GenerateCut(c.bin, c.side_min, c.side_max, dependency, rng);
  const std::string at = Where(c, dependency) + " GenerateCut with Rng(" + std::to_string(seed) +
                         ", " + std::to_string(dependency ? 2 : 1) + ")";
  ASSERT_EQ(cut.items.size(), cut.positions.size()) << at;
  ASSERT_FALSE(cut.items.empty()) << at;
  *pieces += static_cast<int64_t>(cut.items.size());

  // Sizes: the item is its cut position's size (orientation 0), sides in range.
  int64_t volume = 0;
  for (size_t i = 0; i < cut.items.size(); ++i) {
    const Box3& p = cut.positions[i];
    ASSERT_EQ(cut.items[i].size, p.size()) << at << " item " << i;
    for (int32_t side : {p.l, p.w, p.h}) {
      EXPECT_GE(side, c.side_min) << at << " item " << i << " " << testing::BoxString(p);
      EXPECT_LE(side, c.side_max) << at << " item " << i << " " << testing::BoxString(p);
    }
    volume += p.Volume();
  }
  EXPECT_EQ(volume, c.bin.Volume()) << at;

  // Tiling: the checker (voxels up to 64^3, pairwise beyond) finds every piece inside the bin,
  // overlapping none, at its landing height when dropped in sequence order; with the volume
  // equal to the bin's, the pieces tile it exactly.
  const Setting s = PackBackSetting(c.bin);
  const testing::CheckReport report = testing::CheckEpisode(s, cut.items, cut.positions);
  EXPECT_TRUE(report.ok()) << at << "\n" << report.ToString();
  EXPECT_EQ(report.packed_volume, c.bin.Volume()) << at;

  // Order: CUT-1 by bottom z (the tie order is checked separately below); CUT-2 puts every item
  // after all the items it rests on.
  for (size_t i = 1; i < cut.positions.size() && !dependency; ++i) {
    EXPECT_LE(cut.positions[i - 1].z, cut.positions[i].z)
        << at << ": CUT-1 bottom z decreases at item " << i;
  }
  for (size_t i = 0; i < cut.positions.size() && dependency; ++i) {
    const Box3& b = cut.positions[i];
    for (size_t j = 0; j < cut.positions.size(); ++j) {
      const Box3& o = cut.positions[j];
      const bool rests_on = o.z + o.h == b.z && o.x < b.x + b.l && b.x < o.x + o.l &&
                            o.y < b.y + b.w && b.y < o.y + o.w;
      if (rests_on) {
        EXPECT_LT(j, i) << at << ": item " << i << " " << testing::BoxString(b) << " rests on item "
                        << j << " " << testing::BoxString(o) << " which comes later";
      }
    }
  }

  // Pack back through the Environment at the cut positions.
  Environment env(s);
  ASSERT_TRUE(env.Reset(cut.items, 0).ok()) << at;
  for (size_t i = 0; i < cut.positions.size(); ++i) {
    ASSERT_FALSE(env.done()) << at << " done before item " << i;
    auto r = env.StepPlacement(cut.positions[i], /*require_stable=*/false);
    ASSERT_TRUE(r.ok()) << at << " item " << i << " " << testing::BoxString(cut.positions[i])
                        << ": " << r.status().message();
  }
  EXPECT_TRUE(env.done()) << at;
  EXPECT_EQ(env.num_packed(), static_cast<int32_t>(cut.items.size())) << at;
  EXPECT_EQ(env.utilization(), 1.0) << at;  // exactly
}

class Cut : public ::testing::TestWithParam<std::tuple<int, bool>> {};

TEST_P(Cut, TilesTheBinInOrderAndPacksBackToExactlyOneHundredPercent) {
  const auto [case_index, dependency] = GetParam();
  const CutCase& c = kCases[case_index];
  int64_t pieces = 0;
  for (int seed = 0; seed < c.cuts; ++seed) {
    CheckCut(c, dependency, seed, &pieces);
    if (HasFatalFailure()) return;
  }
  std::printf("[cut] %s: %d cuts, %lld pieces\n", Where(c, dependency).c_str(), c.cuts,
              static_cast<long long>(pieces));
}

INSTANTIATE_TEST_SUITE_P(Cases, Cut,
                         ::testing::Combine(::testing::Range(0, static_cast<int>(kCases.size())),
                                            ::testing::Bool()),
                         [](const ::testing::TestParamInfo<std::tuple<int, bool>>& info) {
                           const CutCase& c = kCases[std::get<0>(info.param)];
                           return std::string(std::get<1>(info.param) ? "cut2" : "cut1") + "_bin" +
                                  std::to_string(c.bin.l) + "x" + std::to_string(c.bin.w) + "x" +
                                  std::to_string(c.bin.h) + "_sides" + std::to_string(c.side_min) +
                                  "to" + std::to_string(c.side_max);
                         });

// CUT-1 is sorted by bottom z with ties in random order (core/item_source.h). Until 2026-12-18
// ties were broken by (y, x): a policy trained on that order rebuilt the cut row by row (99.5%
// on generated sequences) and packed 59% of the public CUT-1 file, whose first layer cannot be in
// (z, y, x) or (z, x, y) order (docs/settings.md). Checked here: z never decreases, ties are not
// in raster order in most cuts, and the order depends on the generator (two seeds differ).
TEST(CutOrder, Cut1IsByBottomZWithTiesInRandomOrder) {
  int raster = 0;
  for (int seed = 0; seed < 300; ++seed) {
    Rng rng(seed, 1);
    const CutSequence cut = GenerateCut({10, 10, 10}, 2, 5, false, rng);
    bool in_raster = true;
    for (size_t i = 1; i < cut.positions.size(); ++i) {
      const Box3& a = cut.positions[i - 1];
      const Box3& b = cut.positions[i];
      ASSERT_LE(a.z, b.z) << "seed " << seed << " item " << i;
      in_raster &= std::tie(a.z, a.y, a.x) < std::tie(b.z, b.y, b.x);
    }
    raster += in_raster;
  }
  EXPECT_LT(raster, 30) << raster << " of 300 CUT-1 cuts are in (z, y, x) order";
}

TEST(CutSettings, GeneratedSequencesFillTheBin) {
  for (const std::string name : {"zhao-cut1", "zhao-cut2", "zhao-cut1-o1", "zhao-cut2-o1"}) {
    auto s = NamedSetting(name);
    ASSERT_TRUE(s.ok()) << name;
    for (uint64_t index = 0; index < 100; ++index) {
      auto seq = GenerateSequence(*s, 7, index);
      ASSERT_TRUE(seq.ok()) << name;
      int64_t volume = 0;
      for (const Item& it : *seq) {
        volume += it.size.Volume();
        for (int32_t side : {it.size.l, it.size.w, it.size.h}) {
          EXPECT_GE(side, s->items.side_min) << name << " " << index;
          EXPECT_LE(side, s->items.side_max) << name << " " << index;
        }
      }
      EXPECT_EQ(volume, s->BinVolume()) << name << " index " << index;
    }
  }
}

// Which of the cut positions a candidate scheme offers, on the oracle path (every earlier piece at
// its own cut position, under the preset's zhao-area rule, candidates uncapped). fc lists every
// feasible grid position, so it must offer every cut position (each rests fully on earlier
// pieces or the floor, so it is also stable); EMS corners miss some (printed: the figure quoted in
// docs/learned_results.md, "Why CUT-1 and CUT-2 fall short").
TEST(CutReachability, FcOffersEveryCutPositionEmsMissesSome) {
  for (const std::string name : {"zhao-cut1", "zhao-cut2"}) {
    for (const std::string scheme : {"fc", "ems"}) {
      Setting s = *NamedSetting(name);
      ASSERT_TRUE(ApplyOverride(s, "scheme=" + scheme).ok());
      ASSERT_TRUE(ApplyOverride(s, "capacity.max_candidates=2000").ok());
      ASSERT_TRUE(ApplyOverride(s, "capacity.max_ems=1024").ok());
      int64_t pieces = 0, offered = 0, whole = 0;
      const int cuts = 200;
      for (int seed = 0; seed < cuts; ++seed) {
        Rng rng(seed, 3);
        const CutSequence cut = GenerateCut(s.bin, s.items.side_min, s.items.side_max,
                                            s.items.kind == ItemSourceKind::kCut2, rng);
        Environment env(s);
        ASSERT_TRUE(env.Reset(cut.items, 0).ok());
        bool all = true;
        for (size_t i = 0; i < cut.positions.size() && !env.done(); ++i) {
          const Box3& p = cut.positions[i];
          bool found = false;
          const CandidateSet& c = env.candidates();
          for (int32_t k = 0; k < c.n && !found; ++k) found = c.placement(k) == p;
          ++pieces;
          offered += found;
          all &= found;
          if (scheme == "fc") {
            ASSERT_TRUE(found) << name << " cut " << seed << " piece " << i << " "
                               << testing::BoxString(p) << " is not an fc candidate";
          }
          // Stable by construction: the rule must accept it (require_stable).
          auto r = env.StepPlacement(p, /*require_stable=*/true);
          ASSERT_TRUE(r.ok()) << name << " " << scheme << " cut " << seed << " piece " << i << ": "
                              << r.status().message();
        }
        // With EMS the episode may end early: a piece with no EMS candidate at all ends it.
        if (scheme == "fc") {
          EXPECT_TRUE(env.done());
          EXPECT_EQ(env.utilization(), 1.0) << name << " cut " << seed;
        }
        whole += all && env.utilization() == 1.0;
      }
      if (scheme == "ems") {
        EXPECT_LT(offered, pieces) << name;
      }
      std::printf(
          "[cut] %s scheme=%s: %.1f%% of %lld cut positions offered, %.1f%% of %d cuts "
          "rebuildable from candidates alone\n",
          name.c_str(), scheme.c_str(), 100.0 * offered / pieces, static_cast<long long>(pieces),
          100.0 * whole / cuts, cuts);
    }
  }
}

// The public files carry no positions; each sequence must still sum to the bin volume.
TEST(CutPublicFiles, EverySequenceSumsToTheBinVolume) {
  const char* src = std::getenv("PACKTREE_SOURCE_DIR");
  if (src == nullptr) GTEST_SKIP() << "PACKTREE_SOURCE_DIR not set (run through ctest)";
  const std::string dir = std::string(src) + "/../shared/data/zhao2021/";
  for (const std::string file : {"cut1.csv", "cut2.csv"}) {
    const std::string path = dir + file;
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not found";
    auto read = ReadSequenceCsv(path);
    ASSERT_TRUE(read.ok()) << read.status().message();
    ASSERT_EQ(read->sequences.size(), 2100u) << path;
    int64_t items = 0;
    for (size_t i = 0; i < read->sequences.size(); ++i) {
      int64_t volume = 0;
      for (const Item& it : read->sequences[i]) {
        volume += it.size.Volume();
        for (int32_t side : {it.size.l, it.size.w, it.size.h}) {
          EXPECT_GE(side, 2) << path << " seq " << read->ids[i];
          EXPECT_LE(side, 5) << path << " seq " << read->ids[i];
        }
      }
      EXPECT_EQ(volume, 1000) << path << " seq " << read->ids[i];
      items += static_cast<int64_t>(read->sequences[i].size());
    }
    std::printf("[cut] %s: %zu sequences, %lld items, each summing to 1000\n", path.c_str(),
                read->sequences.size(), static_cast<long long>(items));
  }
}

}  // namespace
}  // namespace packtree
