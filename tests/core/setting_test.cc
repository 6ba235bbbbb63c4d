// Settings: every preset validates; overrides apply and name the key on error.
#include "core/setting.h"

#include <gtest/gtest.h>

#include <set>
#include <tuple>

#include "core/item_source.h"

namespace packtree {
namespace {

TEST(Setting, EveryPresetValidatesAndGenerates) {
  for (const auto& name : NamedSettingNames()) {
    auto s = NamedSetting(name);
    ASSERT_TRUE(s.ok()) << name;
    EXPECT_TRUE(s->Validate().ok()) << name << ": " << s->Validate().message();
    auto seq = GenerateSequence(*s, 1, 0);
    ASSERT_TRUE(seq.ok()) << name;
    EXPECT_TRUE(ValidateSequenceForSetting(*s, *seq, 0).ok()) << name;
  }
}

TEST(Setting, UnknownNameListsKnownOnes) {
  auto s = NamedSetting("pct-s9");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("pct-s1"), std::string::npos);
}

TEST(Setting, Overrides) {
  Setting s = *NamedSetting("pct-s1");
  ASSERT_TRUE(ApplyOverride(s, "scheme=ev").ok());
  EXPECT_EQ(s.scheme, CandidateScheme::kEv);
  ASSERT_TRUE(ApplyOverride(s, "capacity.max_candidates=300").ok());
  EXPECT_EQ(s.capacity.max_candidates, 300);
  ASSERT_TRUE(ApplyOverride(s, "bin=20x30x40").ok());
  EXPECT_EQ(s.bin, (Size3{20, 30, 40}));
  Status bad = ApplyOverride(s, "orientations=3");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("orientations"), std::string::npos);
  EXPECT_NE(ApplyOverride(s, "nonsense=1").message().find("unknown key 'nonsense'"),
            std::string::npos);
  EXPECT_NE(ApplyOverride(s, "capacity.max_items=abc").message().find("not an integer"),
            std::string::npos);
  EXPECT_FALSE(ApplyOverride(s, "noequals").ok());
  EXPECT_EQ(s.fc_range, FcRange::kFull);
  ASSERT_TRUE(ApplyOverride(s, "fc_range=reference").ok());
  EXPECT_EQ(s.fc_range, FcRange::kReference);
  bad = ApplyOverride(s, "fc_range=half");
  EXPECT_NE(bad.message().find("'fc_range'"), std::string::npos) << bad.message();
  EXPECT_EQ(s.fc_range, FcRange::kReference);  // a rejected override changes nothing
}

TEST(ItemSource, UniformSetCoversAllTypesAndContinuousRespectsSteps) {
  Setting s = *NamedSetting("pct-s1");
  std::set<std::tuple<int, int, int>> types;
  for (uint64_t k = 0; k < 40; ++k) {
    const ItemSequence seq = *GenerateSequence(s, 3, k);
    for (const Item& it : seq) {
      ASSERT_GE(std::min({it.size.l, it.size.w, it.size.h}), 1);
      ASSERT_LE(std::max({it.size.l, it.size.w, it.size.h}), 5);
      types.insert({it.size.l, it.size.w, it.size.h});
    }
  }
  EXPECT_EQ(types.size(), 125u);
  Setting c1 = *NamedSetting("pct-c1");
  const ItemSequence c1_seq = *GenerateSequence(c1, 3, 0);
  for (const Item& it : c1_seq) {
    EXPECT_EQ(it.size.h % 100, 0);
    EXPECT_GE(it.size.l, 100);
    EXPECT_LE(it.size.l, 500);
  }
  Setting s3 = *NamedSetting("pct-s3");
  double sum = 0;
  int n = 0;
  const ItemSequence s3_seq = *GenerateSequence(s3, 3, 0);
  for (const Item& it : s3_seq) {
    EXPECT_GT(it.density, 0.0f);
    EXPECT_LE(it.density, 1.0f);
    sum += it.density;
    ++n;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.1);
}

TEST(ItemSource, RejectsItemsLargerThanTheBin) {
  Setting s = *NamedSetting("pct-s1");
  ItemSequence seq{{{3, 3, 3}, 1.0f}, {{11, 2, 2}, 1.0f}};
  Status st = ValidateSequenceForSetting(s, seq, 4);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("sequence 4 item 1 (11x2x2) is larger than the bin"),
            std::string::npos)
      << st.message();
  // With 6 orientations a 2x2x11 item still does not fit a 10-bin; a 10x2x2 does in any set.
  s.orientation_count = 6;
  EXPECT_FALSE(ValidateSequenceForSetting(s, {{{2, 2, 11}, 1.0f}}, 0).ok());
  EXPECT_TRUE(ValidateSequenceForSetting(s, {{{2, 10, 2}, 1.0f}}, 0).ok());
}

TEST(ItemSource, SideStepDrawsEveryValueOfItsGridAndNothingElse) {
  Setting s = *NamedSetting("pct-s1");
  ASSERT_TRUE(ApplyOverride(s, "bin=100x100x100").ok());
  ASSERT_TRUE(ApplyOverride(s, "items.side_min=10").ok());
  ASSERT_TRUE(ApplyOverride(s, "items.side_max=50").ok());
  ASSERT_TRUE(ApplyOverride(s, "items.side_step=10").ok());
  ASSERT_TRUE(ApplyOverride(s, "capacity.max_ems=1024").ok());
  ASSERT_TRUE(s.Validate().ok()) << s.Validate().message();
  std::set<std::tuple<int, int, int>> types;
  std::set<int> sides;
  for (uint64_t k = 0; k < 20; ++k)
    for (const Item& it : *GenerateSequence(s, 7, k)) {
      types.insert({it.size.l, it.size.w, it.size.h});
      for (int32_t d : {it.size.l, it.size.w, it.size.h}) sides.insert(d);
    }
  EXPECT_EQ(sides, (std::set<int>{10, 20, 30, 40, 50}));
  EXPECT_EQ(types.size(), 125u);  // 3,000 draws over 125 equally likely types
  // Step 1 is the default and draws exactly what the setting drew before the key existed.
  Setting a = *NamedSetting("seed-c1"), b = a;
  ASSERT_TRUE(ApplyOverride(b, "items.side_step=1").ok());
  for (uint64_t k = 0; k < 3; ++k) {
    const ItemSequence x = *GenerateSequence(a, 3, k), y = *GenerateSequence(b, 3, k);
    ASSERT_EQ(x.size(), y.size());
    for (size_t i = 0; i < x.size(); ++i) EXPECT_TRUE(x[i].size == y[i].size);
  }
  EXPECT_NE(s.Definition().find("sides 10..50 step 10"), std::string::npos) << s.Definition();
}

TEST(ItemSource, SideStepIsValidated) {
  auto message = [](const std::string& preset, std::vector<std::string> overrides) {
    Setting s = *NamedSetting(preset);
    for (const auto& kv : overrides) {
      Status st = ApplyOverride(s, kv);
      if (!st.ok()) return st.message();
    }
    return s.Validate().message();
  };
  EXPECT_NE(message("seed-e1", {"items.side_step=0"}).find("out of range"), std::string::npos);
  EXPECT_NE(message("seed-e1", {"items.side_step=15"}).find("field 'items.side_step' must divide"),
            std::string::npos);
  EXPECT_NE(message("pct-c1", {"items.side_step=100"}).find("cannot be combined with height_step"),
            std::string::npos);
  EXPECT_NE(message("zhao-cut2", {"items.side_step=3"}).find("not to the cut generators"),
            std::string::npos);
  EXPECT_EQ(message("seed-e1", {"items.side_step=20"}), "");  // 10, 30, 50
}

TEST(Setting, SeedPresetsAreTheTable1EnvironmentAndTheOldOnesAreRenamed) {
  const Setting e1 = *NamedSetting("seed-e1"), e2 = *NamedSetting("seed-e2");
  const Setting c1 = *NamedSetting("seed-c1"), c2 = *NamedSetting("seed-c2");
  EXPECT_EQ(e1.items.kind, ItemSourceKind::kUniformSet);
  EXPECT_EQ(e1.items.side_step, 10);
  EXPECT_EQ(e1.orientation_count, 2);
  EXPECT_EQ(e1.stability, StabilityRule::kPctMassflow);
  EXPECT_EQ(e2.orientation_count, 6);
  EXPECT_EQ(e2.stability, StabilityRule::kNone);
  EXPECT_EQ(e2.items.side_step, 10);
  // The old seed-e1/e2: integer sides uniform in [10, 50], mass-flow stability, 2 / 6 orientations.
  for (const Setting* c : {&c1, &c2}) {
    EXPECT_EQ(c->items.kind, ItemSourceKind::kContinuous);
    EXPECT_EQ(c->items.side_step, 1);
    EXPECT_EQ(c->items.side_min, 10);
    EXPECT_EQ(c->items.side_max, 50);
    EXPECT_EQ(c->stability, StabilityRule::kPctMassflow);
    EXPECT_TRUE(c->bin == (Size3{100, 100, 100}));
  }
  EXPECT_EQ(c1.orientation_count, 2);
  EXPECT_EQ(c2.orientation_count, 6);
  EXPECT_NE(e1.Definition(), c1.Definition());
  // The 6-orientation variants of the Zhao et al. presets.
  for (const char* name : {"zhao-rs-o6", "zhao-cut1-o6", "zhao-cut2-o6"}) {
    StatusOr<Setting> z = NamedSetting(name);
    ASSERT_TRUE(z.ok()) << name;
    EXPECT_EQ(z->orientation_count, 6);
    EXPECT_EQ(z->stability, StabilityRule::kZhaoArea);
  }
}

}  // namespace
}  // namespace packtree
