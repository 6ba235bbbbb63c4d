// The RTDE codec: header bytes (big-endian), package framing from a byte stream, the control
// requests and replies, and data packages of every type round-tripping exactly.
#include "deploy/robot/rtde.h"

#include <gtest/gtest.h>

#include <cmath>

namespace packtree::deploy::robot::rtde {
namespace {

std::string Bytes(std::initializer_list<int> b) {
  std::string s;
  for (int v : b) s.push_back(static_cast<char>(v));
  return s;
}

TEST(RtdeTest, HeaderIsBigEndianSizeThenType) {
  EXPECT_EQ(Encode(kRequestProtocolVersion, ProtocolVersionRequest(2)),
            Bytes({0x00, 0x05, 'V', 0x00, 0x02}));
  EXPECT_EQ(Encode(kStart, ""), Bytes({0x00, 0x03, 'S'}));
  // Output setup: frequency 125.0 as a big-endian IEEE double, then the names.
  EXPECT_EQ(Encode(kSetupOutputs, SetupOutputsRequest(125, {"a", "bc"})),
            Bytes({0x00, 0x0F, 'O', 0x40, 0x5F, 0x40, 0, 0, 0, 0, 0, 'a', ',', 'b', 'c'}));
}

TEST(RtdeTest, FramesPackagesFromAByteStream) {
  const std::string stream = Encode(kStart, "") + Encode(kTextMessage, "hello") +
                             Encode(kRequestProtocolVersion, ProtocolVersionRequest(2));
  std::string buffer;
  std::vector<Package> got;
  for (char byte : stream) {  // one byte at a time: every split point
    buffer.push_back(byte);
    Package p;
    StatusOr<bool> taken = TakePackage(buffer, &p);
    ASSERT_TRUE(taken.ok());
    if (*taken) got.push_back(p);
  }
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].type, kStart);
  EXPECT_EQ(got[0].payload, "");
  EXPECT_EQ(got[1].payload, "hello");
  EXPECT_EQ(*ParseProtocolVersionRequest(got[2].payload), 2);
  EXPECT_TRUE(buffer.empty());
  std::string bad = Bytes({0x00, 0x02, 'S'});
  Package p;
  EXPECT_EQ(TakePackage(bad, &p).status().code(), StatusCode::kDataLoss);
}

TEST(RtdeTest, ControlRepliesRoundTrip) {
  EXPECT_TRUE(*ParseAcceptedReply(AcceptedReply(true)));
  EXPECT_FALSE(*ParseAcceptedReply(AcceptedReply(false)));
  EXPECT_FALSE(ParseAcceptedReply("").ok());
  EXPECT_FALSE(ParseProtocolVersionRequest(Bytes({2})).ok());
  StatusOr<SetupOutputs> setup =
      ParseSetupOutputsRequest(SetupOutputsRequest(500, {"timestamp", "actual_TCP_pose"}));
  ASSERT_TRUE(setup.ok());
  EXPECT_EQ(setup->frequency, 500);
  EXPECT_EQ(setup->names, (std::vector<std::string>{"timestamp", "actual_TCP_pose"}));
  StatusOr<Recipe> recipe =
      ParseSetupOutputsReply(SetupOutputsReply(3, {"DOUBLE", "VECTOR6D"}), setup->names);
  ASSERT_TRUE(recipe.ok());
  EXPECT_EQ(recipe->id, 3);
  EXPECT_EQ(recipe->types, (std::vector<FieldType>{FieldType::kDouble, FieldType::kVector6d}));
  StatusOr<Recipe> missing =
      ParseSetupOutputsReply(SetupOutputsReply(1, {"DOUBLE", "NOT_FOUND"}), setup->names);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("actual_TCP_pose"), std::string::npos);
  EXPECT_FALSE(ParseSetupOutputsReply(SetupOutputsReply(1, {"DOUBLE"}), setup->names).ok());
}

TEST(RtdeTest, DataPackagesOfEveryTypeRoundTrip) {
  Recipe recipe;
  recipe.id = 1;
  const char* names[] = {"BOOL",   "UINT8",    "UINT32",   "UINT64",       "INT32",
                         "DOUBLE", "VECTOR3D", "VECTOR6D", "VECTOR6INT32", "VECTOR6UINT32"};
  for (const char* n : names) {
    recipe.names.push_back(std::string("f_") + n);
    recipe.types.push_back(*ParseFieldType(n));
    EXPECT_STREQ(ToString(recipe.types.back()), n);
  }
  DataPackage data;
  data.recipe_id = 1;
  data.values = {{1},
                 {255},
                 {4294967295.0},
                 {9007199254740991.0},
                 {-2147483648.0},
                 {-0.1234567890123},
                 {1.5, -2.5, 1e-300},
                 {0.1, 0.2, 0.3, 3.141592653589793, -3.141592653589793, 1e300},
                 {-1, 2, -3, 2147483647.0, -7, 0},
                 {0, 1, 2, 3, 4, 4294967295.0}};
  const std::string payload = EncodeData(recipe, data);
  // 1 id + 1 + 1 + 4 + 8 + 4 + 8 + 24 + 48 + 24 + 24 bytes.
  EXPECT_EQ(payload.size(), 147u);
  StatusOr<DataPackage> back = DecodeData(recipe, payload);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->values.size(), data.values.size());
  for (size_t i = 0; i < data.values.size(); ++i)
    for (int k = 0; k < ValueCount(recipe.types[i]); ++k)
      EXPECT_EQ(back->values[i][k], data.values[i][k]) << names[i] << "[" << k << "]";
  EXPECT_FALSE(DecodeData(recipe, payload.substr(0, payload.size() - 1)).ok());
  EXPECT_FALSE(DecodeData(recipe, payload + "x").ok());
  Recipe other = recipe;
  other.id = 2;
  EXPECT_EQ(DecodeData(other, payload).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(ParseFieldType("NOT_FOUND").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace packtree::deploy::robot::rtde
