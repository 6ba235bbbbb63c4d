// Checkpoints: exact round trip, byte-identical files, and one clear error line for each way a
// file can be bad (missing, truncated, garbage, wrong schema, changed layout, flipped byte);
// schema version 1 files (positional counters, both layouts) load into the named fields.
#include "model/checkpoint.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/random.h"
#include "tests/model/checkpoint_v1.h"
#include "tests/model/files.h"

namespace packtree::model {
namespace {

using testing::ReadBytes;
using testing::TempDir;

Checkpoint Sample() {
  Checkpoint c;
  c.config_json = R"({"setting":"pct-s1","seed":3})";
  c.param_names = {"encoder.w", "encoder.b", "pointer.w"};
  c.param_rows = {4, 1, 3};
  c.param_cols = {5, 5, 7};
  for (int i = 0; i < 4 * 5 + 5 + 21; ++i) c.params.push_back(1.0f + 0.25f * i);
  c.adam_m.assign(c.params.size(), 0.5f);
  c.adam_v.assign(c.params.size(), 0.125f);
  c.adam_m[3] = -2.0f;
  c.adam_step = 17;
  c.env_steps = 20000;
  c.updates = 40;
  c.episodes = 123;
  c.best_validation = 0.6875;
  c.rng_state = {1, 2, 0xFFFFFFFFFFFFFFFFull, 4, 5, 6, 7, 8};
  c.slot_episodes = {0, 3, 1};
  c.slot_actions = {{4, 0, 2}, {}, {7}};
  c.wall_ms = 98765;
  c.rollout_ms = 50000;
  c.update_ms = 30000;
  c.validation_ms = 4000;
  c.split_since_ms = 1234;
  return c;
}

void ExpectEqual(const Checkpoint& a, const Checkpoint& b) {
  EXPECT_EQ(a.config_json, b.config_json);
  EXPECT_EQ(a.param_names, b.param_names);
  EXPECT_EQ(a.param_rows, b.param_rows);
  EXPECT_EQ(a.param_cols, b.param_cols);
  EXPECT_EQ(a.params, b.params);
  EXPECT_EQ(a.adam_m, b.adam_m);
  EXPECT_EQ(a.adam_v, b.adam_v);
  EXPECT_EQ(a.adam_step, b.adam_step);
  EXPECT_EQ(a.env_steps, b.env_steps);
  EXPECT_EQ(a.updates, b.updates);
  EXPECT_EQ(a.episodes, b.episodes);
  EXPECT_EQ(a.best_validation, b.best_validation);
  EXPECT_EQ(a.rng_state, b.rng_state);
  EXPECT_EQ(a.slot_episodes, b.slot_episodes);
  EXPECT_EQ(a.slot_actions, b.slot_actions);
  EXPECT_EQ(a.wall_ms, b.wall_ms);
  EXPECT_EQ(a.rollout_ms, b.rollout_ms);
  EXPECT_EQ(a.update_ms, b.update_ms);
  EXPECT_EQ(a.validation_ms, b.validation_ms);
  EXPECT_EQ(a.split_since_ms, b.split_since_ms);
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

TEST(Checkpoint, RoundTripIsExact) {
  const std::string dir = TempDir("ckpt_roundtrip");
  const Checkpoint c = Sample();
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", c).ok());
  StatusOr<Checkpoint> back =
      LoadCheckpoint(dir + "/a.h5", c.param_names, c.param_rows, c.param_cols);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ExpectEqual(c, *back);
  // Only the checkpoint is left in the folder (the temporary file was renamed).
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Checkpoint, EmptyOptionalPartsRoundTrip) {
  const std::string dir = TempDir("ckpt_empty");
  Checkpoint c = Sample();
  c.adam_m.clear();
  c.adam_v.clear();
  c.rng_state.clear();
  c.slot_episodes.clear();
  c.slot_actions.clear();
  c.config_json.clear();
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", c).ok());
  StatusOr<Checkpoint> back = LoadCheckpoint(dir + "/a.h5");
  ASSERT_TRUE(back.ok()) << back.status().message();
  ExpectEqual(c, *back);
}

TEST(Checkpoint, SameContentGivesByteIdenticalFiles) {
  const std::string dir = TempDir("ckpt_bytes");
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", Sample()).ok());
  ASSERT_TRUE(SaveCheckpoint(dir + "/b.h5", Sample()).ok());
  const std::string a = ReadBytes(dir + "/a.h5"), b = ReadBytes(dir + "/b.h5");
  ASSERT_GT(a.size(), 0u);
  EXPECT_TRUE(a == b);
  Checkpoint other = Sample();
  other.params[5] += 1.0f;
  ASSERT_TRUE(SaveCheckpoint(dir + "/c.h5", other).ok());
  EXPECT_FALSE(a == ReadBytes(dir + "/c.h5"));
}

TEST(Checkpoint, OverwriteReplacesAtomically) {
  const std::string dir = TempDir("ckpt_overwrite");
  Checkpoint c = Sample();
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", c).ok());
  c.updates = 41;
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", c).ok());
  EXPECT_EQ(LoadCheckpoint(dir + "/a.h5")->updates, 41);
}

TEST(Checkpoint, SaveRejectsInconsistentShapesAndUnwritableFolders) {
  const std::string dir = TempDir("ckpt_bad_save");
  Checkpoint c = Sample();
  c.params.pop_back();
  Status st = SaveCheckpoint(dir + "/a.h5", c);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("the shapes cover 46 parameters but the buffer holds 45"),
            std::string::npos)
      << st.message();
  st = SaveCheckpoint(dir + "/no/such/folder/a.h5", Sample());
  EXPECT_EQ(st.code(), StatusCode::kIoError);
  EXPECT_NE(st.message().find(dir + "/no/such/folder/a.h5"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.h5"));
}

// The generators' part of resuming: an Rng stored mid-stream and restored continues with exactly
// the numbers the uninterrupted generator draws.
TEST(Checkpoint, RestoredGeneratorContinuesBitIdentically) {
  const std::string dir = TempDir("ckpt_rng");
  Rng a(123, 4), b(9, 1);
  for (int i = 0; i < 1000; ++i) a.NextU64(), b.Below(17);
  Checkpoint c = Sample();
  c.rng_state.assign(8, 0);
  a.GetState(c.rng_state.data());
  b.GetState(c.rng_state.data() + 4);
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", c).ok());
  StatusOr<Checkpoint> back = LoadCheckpoint(dir + "/a.h5");
  ASSERT_TRUE(back.ok());
  Rng ra, rb;
  ra.SetState(back->rng_state.data());
  rb.SetState(back->rng_state.data() + 4);
  for (int i = 0; i < 1000; ++i) {
    ASSERT_EQ(ra.NextU64(), a.NextU64());
    ASSERT_EQ(rb.NextDouble(), b.NextDouble());
  }
}

TEST(Checkpoint, MissingFile) {
  StatusOr<Checkpoint> r = LoadCheckpoint("/nonexistent/ckpt.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(r.status().message(), "checkpoint /nonexistent/ckpt.h5: no such file");
}

TEST(Checkpoint, TruncatedAndGarbageFiles) {
  const std::string dir = TempDir("ckpt_truncated");
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", Sample()).ok());
  const std::string bytes = ReadBytes(dir + "/a.h5");
  for (size_t keep : {size_t{0}, size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
    WriteBytes(dir + "/t.h5", bytes.substr(0, keep));
    StatusOr<Checkpoint> r = LoadCheckpoint(dir + "/t.h5");
    ASSERT_FALSE(r.ok()) << "kept " << keep;
    EXPECT_EQ(r.status().code(), StatusCode::kDataLoss) << r.status().message();
    EXPECT_EQ(r.status().message().find("checkpoint " + dir + "/t.h5: "), 0u);
    EXPECT_EQ(r.status().message().find('\n'), std::string::npos);
  }
  WriteBytes(dir + "/g.h5", "seq,idx,l,w,h\n0,0,1,2,3\n");
  StatusOr<Checkpoint> r = LoadCheckpoint(dir + "/g.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "checkpoint " + dir +
                                      "/g.h5: not a packtree checkpoint (truncated or corrupt: "
                                      "no file trailer)");
  // A cut that happens to keep a whole trailer-sized tail still fails: the recorded length.
  std::string spliced =
      bytes.substr(0, bytes.size() / 2) + bytes.substr(bytes.size() - kCheckpointTrailerBytes);
  WriteBytes(dir + "/s.h5", spliced);
  r = LoadCheckpoint(dir + "/s.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("bytes of HDF5 data, the file holds"), std::string::npos)
      << r.status().message();
}

TEST(Checkpoint, FileTrailerIsTheCrc32OfTheHdf5Part) {
  const std::string dir = TempDir("ckpt_trailer");
  ASSERT_TRUE(SaveCheckpoint(dir + "/a.h5", Sample()).ok());
  const std::string bytes = ReadBytes(dir + "/a.h5");
  ASSERT_GT(bytes.size(), kCheckpointTrailerBytes);
  const size_t length = bytes.size() - kCheckpointTrailerBytes;
  const auto* t = reinterpret_cast<const unsigned char*>(bytes.data()) + length;
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(t), 8), "PKTRCKPT");
  uint64_t recorded = 0;
  for (int i = 0; i < 8; ++i) recorded |= uint64_t{t[8 + i]} << (8 * i);
  uint32_t crc = 0, version = 0;
  for (int i = 0; i < 4; ++i) crc |= uint32_t{t[16 + i]} << (8 * i);
  for (int i = 0; i < 4; ++i) version |= uint32_t{t[20 + i]} << (8 * i);
  EXPECT_EQ(recorded, length);
  EXPECT_EQ(crc, Crc32(bytes.data(), length));
  EXPECT_EQ(version, kCheckpointTrailerVersion);
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);  // the CRC-32 check value
  // The HDF5 part alone is an ordinary HDF5 file; sealing it again gives the same bytes.
  WriteBytes(dir + "/b.h5", bytes.substr(0, length));
  ASSERT_TRUE(SealCheckpointFile(dir + "/b.h5").ok());
  EXPECT_EQ(ReadBytes(dir + "/b.h5"), bytes);
  ASSERT_TRUE(SealCheckpointFile(dir + "/b.h5").ok());  // replaces, does not stack trailers
  EXPECT_EQ(ReadBytes(dir + "/b.h5"), bytes);
  // An unsealed HDF5 file is refused before HDF5 reads it, with a hint.
  WriteBytes(dir + "/c.h5", bytes.substr(0, length));
  StatusOr<Checkpoint> r = LoadCheckpoint(dir + "/c.h5");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no packtree file trailer"), std::string::npos)
      << r.status().message();
}

TEST(Checkpoint, WrongSchemaVersion) {
  const std::string dir = TempDir("ckpt_schema");
  const std::string path = dir + "/a.h5";
  ASSERT_TRUE(SaveCheckpoint(path, Sample()).ok());
  {  // rewrite the schema_version attribute in place
    hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
    const int32_t v = kCheckpointSchemaVersion + 1;
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_INT32, &v), 0);
    H5Aclose(a);
    H5Fclose(f);
  }
  // HDF5 truncates the file to its own end when it closes a file it wrote to: the edit dropped
  // the trailer, so the file is refused until it is sealed again.
  StatusOr<Checkpoint> r = LoadCheckpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no packtree file trailer"), std::string::npos)
      << r.status().message();
  ASSERT_TRUE(SealCheckpointFile(path).ok());
  r = LoadCheckpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(r.status().message(),
            "checkpoint " + path + ": schema version 3, this build reads versions 1 to 2");
}

TEST(Checkpoint, SchemaVersion1CountersLoadIntoTheNamedFields) {
  const std::string dir = TempDir("ckpt_v1");
  const Checkpoint c = Sample();
  // The second layout carries everything.
  ASSERT_TRUE(SaveCheckpoint(dir + "/split.h5", c).ok());
  ASSERT_TRUE(
      testing::RewriteAsVersion1(dir + "/split.h5", testing::Version1Layout::kTimeSplit).ok());
  StatusOr<Checkpoint> split =
      LoadCheckpoint(dir + "/split.h5", c.param_names, c.param_rows, c.param_cols);
  ASSERT_TRUE(split.ok()) << split.status().message();
  ExpectEqual(c, *split);
  // The first layout ends at the wall time: the split counts from it, its parts are 0.
  ASSERT_TRUE(SaveCheckpoint(dir + "/wall.h5", c).ok());
  ASSERT_TRUE(
      testing::RewriteAsVersion1(dir + "/wall.h5", testing::Version1Layout::kWallTimeOnly).ok());
  StatusOr<Checkpoint> wall = LoadCheckpoint(dir + "/wall.h5");
  ASSERT_TRUE(wall.ok()) << wall.status().message();
  Checkpoint expected = c;
  expected.rollout_ms = expected.update_ms = expected.validation_ms = 0;
  expected.split_since_ms = expected.wall_ms;
  ExpectEqual(expected, *wall);
  // Saving it again writes version 2 with the same content.
  ASSERT_TRUE(SaveCheckpoint(dir + "/again.h5", *wall).ok());
  ExpectEqual(expected, *LoadCheckpoint(dir + "/again.h5"));
  // No rollout state: empty counters.
  Checkpoint bare = Sample();
  bare.slot_episodes.clear();
  bare.slot_actions.clear();
  bare.wall_ms = bare.rollout_ms = bare.update_ms = bare.validation_ms = bare.split_since_ms = 0;
  ASSERT_TRUE(SaveCheckpoint(dir + "/bare.h5", bare).ok());
  ASSERT_TRUE(
      testing::RewriteAsVersion1(dir + "/bare.h5", testing::Version1Layout::kTimeSplit).ok());
  StatusOr<Checkpoint> b = LoadCheckpoint(dir + "/bare.h5");
  ASSERT_TRUE(b.ok()) << b.status().message();
  ExpectEqual(bare, *b);
  // Counters that fit neither layout are refused, saying why.
  ASSERT_TRUE(SaveCheckpoint(dir + "/bad.h5", c).ok());
  ASSERT_TRUE(
      testing::RewriteAsVersion1(dir + "/bad.h5", testing::Version1Layout::kTimeSplit, 1).ok());
  StatusOr<Checkpoint> bad = LoadCheckpoint(dir + "/bad.h5");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(bad.status().message(),
            "checkpoint " + dir +
                "/bad.h5: counters (schema version 1) hold 6 values after the slots; the layouts "
                "packtree train wrote hold 1 (the wall time) or 5 (the wall time and its split)");
}

TEST(Checkpoint, InconsistentSlotFieldsAreRefused) {
  const std::string dir = TempDir("ckpt_slots");
  Checkpoint c = Sample();
  c.slot_actions.pop_back();
  EXPECT_EQ(SaveCheckpoint(dir + "/a.h5", c).code(), StatusCode::kInvalidArgument);
}

TEST(Checkpoint, ChangedParameterLayoutNamesTheFirstDifferingTensor) {
  const std::string dir = TempDir("ckpt_layout");
  const std::string path = dir + "/a.h5";
  const Checkpoint c = Sample();
  ASSERT_TRUE(SaveCheckpoint(path, c).ok());
  std::vector<int32_t> cols = c.param_cols;
  cols[1] = 6;
  StatusOr<Checkpoint> r = LoadCheckpoint(path, c.param_names, c.param_rows, cols);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(r.status().message(),
            "checkpoint " + path +
                ": parameter layout changed: tensor 1 is 'encoder.b' 1x5 in the file, the network "
                "expects 'encoder.b' 1x6");
  std::vector<std::string> names = c.param_names;
  names.push_back("value.w");
  std::vector<int32_t> rows = c.param_rows, cols2 = c.param_cols;
  rows.push_back(2);
  cols2.push_back(2);
  r = LoadCheckpoint(path, names, rows, cols2);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("the file has 3 tensors, the network expects 4 (first "
                                      "unmatched: 'value.w')"),
            std::string::npos)
      << r.status().message();
}

TEST(Checkpoint, FlippedParameterByteFailsTheChecksum) {
  const std::string dir = TempDir("ckpt_flip");
  const std::string path = dir + "/a.h5";
  const Checkpoint c = Sample();
  ASSERT_TRUE(SaveCheckpoint(path, c).ok());
  std::string bytes = ReadBytes(path);
  // The parameter buffer is stored contiguously as little-endian float32: find it in the file.
  const std::string needle(reinterpret_cast<const char*>(c.params.data()),
                           c.params.size() * sizeof(float));
  const size_t at = bytes.find(needle);
  ASSERT_NE(at, std::string::npos);
  EXPECT_EQ(bytes.find(needle, at + 1), std::string::npos);
  bytes[at + needle.size() / 2] ^= 0x10;
  WriteBytes(path, bytes);
  StatusOr<Checkpoint> r = LoadCheckpoint(path);  // the file checksum catches it first
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(r.status().message().find("checkpoint " + path + ": file checksum mismatch (stored "),
            0u)
      << r.status().message();
  // Resealed (as a tool that rewrote the file would), the parameter checksum still catches it.
  ASSERT_TRUE(SealCheckpointFile(path).ok());
  r = LoadCheckpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(r.status().message().find("checkpoint " + path + ": parameter checksum mismatch ("), 0u)
      << r.status().message();
}

TEST(Checkpoint, ReplayFileIsNotACheckpoint) {
  const std::string dir = TempDir("ckpt_other");
  const std::string path = dir + "/a.h5";
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Fclose(f);
  ASSERT_TRUE(SealCheckpointFile(path).ok());
  StatusOr<Checkpoint> r = LoadCheckpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "checkpoint " + path +
                                      ": not a packtree checkpoint (attribute format is not "
                                      "'packtree-checkpoint')");
}

}  // namespace
}  // namespace packtree::model
