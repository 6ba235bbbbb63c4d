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

}  // namespace
}  // namespace packtree
