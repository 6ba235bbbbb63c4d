#include "model/checkpoint.h"

#include <hdf5.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <utility>

#include "model/internal/hdf5_util.h"

namespace packtree::model {
namespace {

using internal::FileExists;
using internal::GetLe;
using internal::Handle;
using internal::PutLe;
using internal::ReadWholeFile;
using internal::SilenceHdf5Errors;
using Reader = internal::Hdf5Reader;
using Writer = internal::Hdf5Writer;

std::string Shape(int32_t rows, int32_t cols) {
  return std::to_string(rows) + "x" + std::to_string(cols);
}

// Schema version 1 kept the trainer's state in one positional int64 list `counters`: num_envs n,
// each slot's episode count k (n values), each slot's in-flight actions (its length, then the
// actions), the wall time in milliseconds, and, in the second layout (written from commit 5758e0e
// on), the rollout, update and validation parts and the second the split counts from. The slot
// lists carry their own lengths, so the number of values after them tells the layouts apart:
// 1 (the first) or 5 (the second). Empty counters (a checkpoint not written by packtree train)
// mean no rollout state.
Status ReadVersion1Counters(const std::string& where, const std::vector<int64_t>& v,
                            Checkpoint* c) {
  if (v.empty()) return Status::Ok();
  const auto bad = [&](const std::string& what) {
    return DataLoss(where + "counters (schema version 1) " + what);
  };
  const size_t size = v.size();
  size_t pos = 1;
  const int64_t n = v[0];
  if (n < 0 || static_cast<uint64_t>(n) > size - pos)
    return bad("start with num_envs " + std::to_string(n) + " but hold " + std::to_string(size) +
               " values (truncated or not written by packtree train)");
  c->slot_episodes.assign(v.begin() + pos, v.begin() + pos + n);
  pos += n;
  c->slot_actions.assign(n, {});
  for (int64_t b = 0; b < n; ++b) {
    if (pos >= size) return bad("end before slot " + std::to_string(b) + "'s actions (truncated)");
    const int64_t len = v[pos++];
    if (len < 0 || static_cast<uint64_t>(len) > size - pos)
      return bad("end inside slot " + std::to_string(b) + "'s actions (truncated)");
    for (int64_t i = 0; i < len; ++i) {
      const int64_t a = v[pos++];
      if (a < 0 || a > std::numeric_limits<int32_t>::max())
        return bad("hold the action " + std::to_string(a) + " (corrupt file)");
      c->slot_actions[b].push_back(static_cast<int32_t>(a));
    }
  }
  const size_t rest = size - pos;
  if (rest == 1) {  // the first layout: the wall time only; the split counts from the resume
    c->wall_ms = c->split_since_ms = v[pos];
    return Status::Ok();
  }
  if (rest == 5) {
    c->wall_ms = v[pos];
    c->rollout_ms = v[pos + 1];
    c->update_ms = v[pos + 2];
    c->validation_ms = v[pos + 3];
    c->split_since_ms = v[pos + 4];
    return Status::Ok();
  }
  return bad("hold " + std::to_string(rest) +
             " values after the slots; the layouts packtree train wrote hold 1 (the wall time) or "
             "5 (the wall time and its split)");
}

}  // namespace

uint32_t Crc32(const void* data, size_t n) {
  // zlib's crc32_z takes a z_size_t length, so files beyond 4 GiB need no loop.
  return static_cast<uint32_t>(crc32_z(crc32_z(0L, Z_NULL, 0), static_cast<const Bytef*>(data), n));
}

namespace {

constexpr char kTrailerMagic[8] = {'P', 'K', 'T', 'R', 'C', 'K', 'P', 'T'};

// Whether `bytes` (a whole file) ends in something that starts like a trailer (the magic).
bool EndsInTrailerMagic(const std::string& bytes) {
  return bytes.size() >= kCheckpointTrailerBytes &&
         std::memcmp(bytes.data() + bytes.size() - kCheckpointTrailerBytes, kTrailerMagic,
                     sizeof kTrailerMagic) == 0;
}

// Checks the trailer of `bytes` (the whole file); on success the HDF5 part is bytes[0, length).
Status CheckTrailer(const std::string& where, const std::string& bytes) {
  static const char kHdf5Signature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  const size_t n = bytes.size();
  const auto* end = reinterpret_cast<const unsigned char*>(bytes.data()) + n;
  if (!EndsInTrailerMagic(bytes)) {
    if (n >= 8 && std::memcmp(bytes.data(), kHdf5Signature, 8) == 0)
      return DataLoss(where +
                      "no packtree file trailer at the end: truncated, not a packtree "
                      "checkpoint, or written before checkpoints had one (re-save it)");
    return DataLoss(where + "not a packtree checkpoint (truncated or corrupt: no file trailer)");
  }
  const unsigned char* t = end - kCheckpointTrailerBytes;
  const uint64_t length = GetLe(t + 8, 8);
  const uint32_t stored = static_cast<uint32_t>(GetLe(t + 16, 4));
  const uint32_t version = static_cast<uint32_t>(GetLe(t + 20, 4));
  if (version != kCheckpointTrailerVersion)
    return FailedPrecondition(where + "file trailer version " + std::to_string(version) +
                              ", this build reads version " +
                              std::to_string(kCheckpointTrailerVersion));
  if (length != n - kCheckpointTrailerBytes)
    return DataLoss(where + "the trailer records " + std::to_string(length) +
                    " bytes of HDF5 data, the file holds " +
                    std::to_string(n - kCheckpointTrailerBytes) + " (truncated or spliced)");
  const uint32_t crc = Crc32(bytes.data(), length);
  if (crc != stored) {
    char hex[64];
    std::snprintf(hex, sizeof hex, "stored %08x, computed %08x", stored, crc);
    return DataLoss(where + "file checksum mismatch (" + hex + "): the file is damaged");
  }
  return Status::Ok();
}

}  // namespace

Status SealCheckpointFile(const std::string& path) {
  return internal::ReplaceTrailer(path, "checkpoint " + path + ": ", kTrailerMagic,
                                  kCheckpointTrailerBytes,
                                  [](const char* data, size_t length, unsigned char* trailer) {
                                    PutLe(trailer + 16, Crc32(data, length), 4);
                                    PutLe(trailer + 20, kCheckpointTrailerVersion, 4);
                                  });
}

Status SaveCheckpoint(const std::string& path, const Checkpoint& c) {
  SilenceHdf5Errors();
  const std::string where = "checkpoint " + path + ": ";
  const size_t k = c.param_names.size();
  if (c.param_rows.size() != k || c.param_cols.size() != k)
    return InvalidArgument(where + "param_names, param_rows and param_cols differ in length");
  int64_t total = 0;
  for (size_t i = 0; i < k; ++i) total += int64_t{c.param_rows[i]} * c.param_cols[i];
  if (total != static_cast<int64_t>(c.params.size()))
    return InvalidArgument(where + "the shapes cover " + std::to_string(total) +
                           " parameters but the buffer holds " + std::to_string(c.params.size()));
  if ((!c.adam_m.empty() && c.adam_m.size() != c.params.size()) ||
      c.adam_v.size() != c.adam_m.size())
    return InvalidArgument(where + "optimizer moments must be empty or the size of params");
  if (c.slot_actions.size() != c.slot_episodes.size())
    return InvalidArgument(where + "slot_episodes and slot_actions differ in length");
  std::vector<int64_t> action_counts;
  std::vector<int32_t> actions;
  for (const auto& a : c.slot_actions) {
    action_counts.push_back(static_cast<int64_t>(a.size()));
    actions.insert(actions.end(), a.begin(), a.end());
  }

  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  bool ok;
  {
    internal::ReproducibleFile f = internal::CreateReproducibleFile(temp);
    Handle& file = f.file;
    if (!file.valid()) return IoError(where + "cannot create " + temp);
    Writer w{file.get(), f.dcpl.get()};
    const int32_t schema = kCheckpointSchemaVersion;
    const uint32_t crc = Crc32(c.params.data(), c.params.size() * sizeof(float));
    const int64_t num_params = total;
    w.StringAttribute("format", "packtree-checkpoint");
    w.Attribute("schema_version", H5T_STD_I32LE, H5T_NATIVE_INT32, &schema);
    w.StringAttribute("config_json", c.config_json);
    w.Attribute("params_crc32", H5T_STD_U32LE, H5T_NATIVE_UINT32, &crc);
    w.Attribute("num_params", H5T_STD_I64LE, H5T_NATIVE_INT64, &num_params);
    w.Attribute("adam_step", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.adam_step);
    w.Attribute("env_steps", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.env_steps);
    w.Attribute("updates", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.updates);
    w.Attribute("episodes", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.episodes);
    w.Attribute("best_validation", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &c.best_validation);
    w.Strings("param_names", c.param_names);
    w.Dataset("param_rows", H5T_STD_I32LE, H5T_NATIVE_INT32, c.param_rows.data(), k);
    w.Dataset("param_cols", H5T_STD_I32LE, H5T_NATIVE_INT32, c.param_cols.data(), k);
    w.Dataset("params", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, c.params.data(), c.params.size());
    w.Dataset("adam_m", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, c.adam_m.data(), c.adam_m.size());
    w.Dataset("adam_v", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, c.adam_v.data(), c.adam_v.size());
    w.Dataset("rng_state", H5T_STD_U64LE, H5T_NATIVE_UINT64, c.rng_state.data(),
              c.rng_state.size());
    w.Attribute("wall_ms", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.wall_ms);
    w.Attribute("rollout_ms", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.rollout_ms);
    w.Attribute("update_ms", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.update_ms);
    w.Attribute("validation_ms", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.validation_ms);
    w.Attribute("split_since_ms", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.split_since_ms);
    w.Attribute("proposals_from_update", H5T_STD_I64LE, H5T_NATIVE_INT64, &c.proposals_from_update);
    w.Dataset("slot_episodes", H5T_STD_I64LE, H5T_NATIVE_INT64, c.slot_episodes.data(),
              c.slot_episodes.size());
    w.Dataset("slot_action_counts", H5T_STD_I64LE, H5T_NATIVE_INT64, action_counts.data(),
              action_counts.size());
    w.Dataset("slot_actions", H5T_STD_I32LE, H5T_NATIVE_INT32, actions.data(), actions.size());
    ok = w.ok && file.Close() >= 0;
  }
  if (ok) ok = SealCheckpointFile(temp).ok();
  if (!internal::CommitTemporaryFile(ok, temp, path))
    return IoError(where + "cannot write (disk full or folder not writable?)");
  return Status::Ok();
}

StatusOr<Checkpoint> LoadCheckpoint(const std::string& path,
                                    const std::vector<std::string>& expected_names,
                                    const std::vector<int32_t>& expected_rows,
                                    const std::vector<int32_t>& expected_cols) {
  SilenceHdf5Errors();
  const std::string where = "checkpoint " + path + ": ";
  if (!FileExists(path)) return NotFound(where + "no such file");
  uint64_t file_bytes = 0;
  {
    std::string bytes;
    if (!ReadWholeFile(path, &bytes)) return IoError(where + "cannot read the file");
    PACKTREE_RETURN_IF_ERROR(CheckTrailer(where, bytes));
    file_bytes = bytes.size();
  }
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) return DataLoss(where + "not a readable HDF5 file (truncated or corrupt)");
  Reader r{file.get(), where, Status::Ok()};
  r.file_bytes = file_bytes;
  std::string format;
  if (!r.StringAttribute("format", &format) || format != "packtree-checkpoint")
    return InvalidArgument(where + "not a packtree checkpoint (attribute format is not " +
                           "'packtree-checkpoint')");
  int32_t schema = 0;
  if (!r.Attribute("schema_version", H5T_NATIVE_INT32, &schema)) return r.status;
  if (schema < kCheckpointOldestSchemaVersion || schema > kCheckpointSchemaVersion)
    return FailedPrecondition(where + "schema version " + std::to_string(schema) +
                              ", this build reads versions " +
                              std::to_string(kCheckpointOldestSchemaVersion) + " to " +
                              std::to_string(kCheckpointSchemaVersion));
  Checkpoint c;
  uint32_t stored_crc = 0;
  int64_t num_params = 0;
  r.StringAttribute("config_json", &c.config_json);
  r.Attribute("params_crc32", H5T_NATIVE_UINT32, &stored_crc);
  r.Attribute("num_params", H5T_NATIVE_INT64, &num_params);
  r.Attribute("adam_step", H5T_NATIVE_INT64, &c.adam_step);
  r.Attribute("env_steps", H5T_NATIVE_INT64, &c.env_steps);
  r.Attribute("updates", H5T_NATIVE_INT64, &c.updates);
  r.Attribute("episodes", H5T_NATIVE_INT64, &c.episodes);
  r.Attribute("best_validation", H5T_NATIVE_DOUBLE, &c.best_validation);
  r.Strings("param_names", &c.param_names);
  r.Dataset("param_rows", H5T_NATIVE_INT32, &c.param_rows);
  r.Dataset("param_cols", H5T_NATIVE_INT32, &c.param_cols);
  if (!r.status.ok()) return r.status;

  // The layout first: a changed network is the likelier story than a damaged file.
  const size_t k = c.param_names.size();
  if (c.param_rows.size() != k || c.param_cols.size() != k)
    return DataLoss(where + "param_names, param_rows and param_cols differ in length");
  if (!expected_names.empty()) {
    PACKTREE_CHECK(expected_rows.size() == expected_names.size() &&
                   expected_cols.size() == expected_names.size());
    const size_t common = std::min(k, expected_names.size());
    for (size_t i = 0; i < common; ++i) {
      if (c.param_names[i] != expected_names[i] || c.param_rows[i] != expected_rows[i] ||
          c.param_cols[i] != expected_cols[i])
        return FailedPrecondition(where + "parameter layout changed: tensor " + std::to_string(i) +
                                  " is '" + c.param_names[i] + "' " +
                                  Shape(c.param_rows[i], c.param_cols[i]) +
                                  " in the file, the network expects '" + expected_names[i] + "' " +
                                  Shape(expected_rows[i], expected_cols[i]));
    }
    if (k != expected_names.size())
      return FailedPrecondition(
          where + "parameter layout changed: the file has " + std::to_string(k) +
          " tensors, the network expects " + std::to_string(expected_names.size()) +
          " (first unmatched: '" +
          (k > expected_names.size() ? c.param_names[common] : expected_names[common]) + "')");
  }
  int64_t total = 0;
  for (size_t i = 0; i < k; ++i) {
    if (c.param_rows[i] < 0 || c.param_cols[i] < 0)
      return DataLoss(where + "tensor '" + c.param_names[i] + "' has a negative shape");
    total += int64_t{c.param_rows[i]} * c.param_cols[i];
  }
  r.Dataset("params", H5T_NATIVE_FLOAT, &c.params);
  r.Dataset("adam_m", H5T_NATIVE_FLOAT, &c.adam_m);
  r.Dataset("adam_v", H5T_NATIVE_FLOAT, &c.adam_v);
  r.Dataset("rng_state", H5T_NATIVE_UINT64, &c.rng_state);
  if (schema == 1) {
    std::vector<int64_t> counters;
    r.Dataset("counters", H5T_NATIVE_INT64, &counters);
    if (!r.status.ok()) return r.status;
    PACKTREE_RETURN_IF_ERROR(ReadVersion1Counters(where, counters, &c));
  } else {
    std::vector<int64_t> action_counts;
    std::vector<int32_t> actions;
    r.Attribute("wall_ms", H5T_NATIVE_INT64, &c.wall_ms);
    r.Attribute("rollout_ms", H5T_NATIVE_INT64, &c.rollout_ms);
    r.Attribute("update_ms", H5T_NATIVE_INT64, &c.update_ms);
    r.Attribute("validation_ms", H5T_NATIVE_INT64, &c.validation_ms);
    r.Attribute("split_since_ms", H5T_NATIVE_INT64, &c.split_since_ms);
    // Written since the diffusion proposer (2026-12-18); absent: no proposals ever joined.
    if (H5Aexists(r.file, "proposals_from_update") > 0)
      r.Attribute("proposals_from_update", H5T_NATIVE_INT64, &c.proposals_from_update);
    r.Dataset("slot_episodes", H5T_NATIVE_INT64, &c.slot_episodes);
    r.Dataset("slot_action_counts", H5T_NATIVE_INT64, &action_counts);
    r.Dataset("slot_actions", H5T_NATIVE_INT32, &actions);
    if (!r.status.ok()) return r.status;
    if (action_counts.size() != c.slot_episodes.size())
      return DataLoss(where + "slot_episodes holds " + std::to_string(c.slot_episodes.size()) +
                      " slots, slot_action_counts " + std::to_string(action_counts.size()));
    size_t pos = 0;
    for (int64_t count : action_counts) {
      if (count < 0 || static_cast<uint64_t>(count) > actions.size() - pos)
        return DataLoss(where + "slot_action_counts add up to more than the " +
                        std::to_string(actions.size()) + " slot_actions (corrupt file)");
      c.slot_actions.emplace_back(actions.begin() + pos, actions.begin() + pos + count);
      pos += count;
    }
    if (pos != actions.size())
      return DataLoss(where + "slot_action_counts add up to " + std::to_string(pos) + ", not the " +
                      std::to_string(actions.size()) + " slot_actions (corrupt file)");
  }
  if (static_cast<int64_t>(c.params.size()) != total || num_params != total)
    return DataLoss(where + "parameter buffer holds " + std::to_string(c.params.size()) +
                    " values, the shapes say " + std::to_string(total) + " (truncated?)");
  if ((!c.adam_m.empty() && c.adam_m.size() != c.params.size()) ||
      c.adam_v.size() != c.adam_m.size())
    return DataLoss(where + "optimizer moments do not match the parameter count");
  const uint32_t crc = Crc32(c.params.data(), c.params.size() * sizeof(float));
  if (crc != stored_crc) {
    char hex[64];
    std::snprintf(hex, sizeof hex, "stored %08x, computed %08x", stored_crc, crc);
    return DataLoss(where + "parameter checksum mismatch (" + hex + "): the file is damaged");
  }
  return c;
}

}  // namespace packtree::model
