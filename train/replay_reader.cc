// ReadReplay and ReplayData::View: a replay file back into memory, checked against its /commit
// counts; SettingFromConfigJson: the setting a file's config JSON names.
#include <algorithm>
#include <nlohmann/json.hpp>

#include "core/proposal.h"
#include "rollout/env_batch.h"
#include "train/internal/replay_schema.h"
#include "train/replay_io.h"

namespace packtree::train {

using namespace internal;  // NOLINT: the file layout's names

// ---------------------------------------------------------------------------------------------
// ReadReplay

namespace {

template <typename T>
Status ReadRows(hid_t file, int c, int64_t rows, std::vector<T>* out, const std::string& where) {
  const Column& col = kColumns[c];
  PACKTREE_CHECK(sizeof(T) == TypeSize(col.type) * (sizeof(T) / TypeSize(col.type)));
  const std::string name = ColumnPath(c);
  Handle ds(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) return DataLoss(where + "missing dataset " + name);
  Handle space(H5Dget_space(ds.get()), H5Sclose);
  const int rank = col.width == 1 ? 1 : 2;
  hsize_t dims[2] = {0, 0};
  if (!space.valid() || H5Sget_simple_extent_ndims(space.get()) != rank ||
      H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0 ||
      (rank == 2 && dims[1] != static_cast<hsize_t>(col.width)))
    return DataLoss(where + "dataset " + name + " has an unexpected shape");
  if (dims[0] < static_cast<hsize_t>(rows))
    return DataLoss(where + "dataset " + name + " has " + std::to_string(dims[0]) +
                    " rows but /commit counts " + std::to_string(rows));
  const size_t values = static_cast<size_t>(rows) * col.width;
  out->resize(values * TypeSize(col.type) / sizeof(T));
  if (rows == 0) return Status::Ok();
  const hsize_t start[2] = {0, 0};
  const hsize_t count[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(col.width)};
  Handle mem(H5Screate_simple(rank, count, nullptr), H5Sclose);
  if (H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
      H5Dread(ds.get(), MemoryType(col.type), mem.get(), space.get(), H5P_DEFAULT, out->data()) < 0)
    return DataLoss(where + "cannot read dataset " + name + " (corrupt file?)");
  return Status::Ok();
}

}  // namespace

StatusOr<ReplayData> ReadReplay(const std::string& path) {
  SilenceHdf5Errors();
  const std::string where = "replay " + path + ": ";
  if (!FileExists(path)) return NotFound(where + "no such file");
  // SWMR read opens a file whose SWMR writer is still running or was killed; a file written
  // without SWMR (or closed) opens either way.
  // A SWMR reader retries a metadata read whose checksum fails (up to 100 times by default,
  // sleeping longer each time) in case a writer is mid-update; a corrupt file would hang it for
  // minutes. A few attempts are plenty for a file whose writer is gone or flushes per commit.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.valid()) H5Pset_metadata_read_attempts(fapl.get(), 4);
  const hid_t access = fapl.valid() ? fapl.get() : H5P_DEFAULT;
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, access), H5Fclose);
  if (!file.valid()) file = Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, access), H5Fclose);
  if (!file.valid()) return DataLoss(where + "not a readable HDF5 file (truncated or corrupt)");
  const hid_t f = file.get();
  ReplayData d;
  StatusOr<std::string> format = ReadStringAttribute(f, "format", kMaxStringAttributeBytes);
  if (!format.ok() || *format != "packtree-replay")
    return InvalidArgument(where + "not a packtree replay file (attribute format is not " +
                           "'packtree-replay')");
  StatusOr<std::vector<int32_t>> schema = ReadIntAttribute(f, "schema_version");
  if (!schema.ok()) return DataLoss(where + schema.status().message());
  d.schema_version = (*schema)[0];
  if (d.schema_version < kReplayOldestSchemaVersion || d.schema_version > kReplaySchemaVersion)
    return FailedPrecondition(where + "schema version " + std::to_string(d.schema_version) +
                              ", this build reads versions " +
                              std::to_string(kReplayOldestSchemaVersion) + " to " +
                              std::to_string(kReplaySchemaVersion));
  StatusOr<std::vector<int32_t>> bin = ReadIntAttribute(f, "bin");
  if (!bin.ok() || bin->size() != 3) return DataLoss(where + "attribute 'bin' is missing or bad");
  d.bin = {(*bin)[0], (*bin)[1], (*bin)[2]};
  StatusOr<std::string> config = ReadStringAttribute(f, "config_json", kMaxStringAttributeBytes);
  if (!config.ok()) return DataLoss(where + config.status().message());
  d.config_json = *config;

  int64_t counts[kCommitFields];
  {
    Handle ds(H5Dopen2(f, "commit", H5P_DEFAULT), H5Dclose);
    Handle space(ds.valid() ? H5Dget_space(ds.get()) : -1, H5Sclose);
    if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != kCommitFields ||
        H5Dread(ds.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts) < 0)
      return DataLoss(where + "cannot read dataset /commit");
  }
  for (int i = 0; i < kCommitFields; ++i)
    if (counts[i] < 0) return DataLoss(where + "negative count in /commit");
  const int64_t rows[kNumSpaces] = {counts[kCommitTransitions], counts[kCommitBoxRows],
                                    counts[kCommitCandRows], counts[kCommitEpisodes]};
  d.commits = counts[kCommitCount];
  const int64_t n = rows[kTransitions];

  std::vector<int32_t> sizes;
  std::vector<float> densities;
  std::vector<int32_t> placement;
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpisodeId, n, &d.episode_id, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kStep, n, &d.step, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kAction, n, &d.action, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kHeuristicAction, n, &d.heuristic_action, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kReward, n, &d.reward, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kDone, n, &d.done, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kValue, n, &d.value, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kLogProb, n, &d.log_prob, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kPlacement, n, &placement, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kItemSize, n, &sizes, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kItemDensity, n, &densities, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kNumBoxes, n, &d.num_boxes, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kNumCandidates, n, &d.num_candidates, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxBegin, n, &d.box_begin, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandBegin, n, &d.cand_begin, where));
  d.placement.resize(n);
  d.item.resize(n);
  for (int64_t t = 0; t < n; ++t) {
    const int32_t* p = placement.data() + 6 * t;
    d.placement[t] = {p[0], p[1], p[2], p[3], p[4], p[5]};
    d.item[t].size = {sizes[3 * t], sizes[3 * t + 1], sizes[3 * t + 2]};
    d.item[t].density = densities[t];
  }
  const int64_t nb = rows[kBoxes], nc = rows[kCandidates];
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxX, nb, &d.box_x, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxY, nb, &d.box_y, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxZ, nb, &d.box_z, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxL, nb, &d.box_l, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxW, nb, &d.box_w, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxH, nb, &d.box_h, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxDensity, nb, &d.box_density, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandX, nc, &d.cand_x, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandY, nc, &d.cand_y, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandZ, nc, &d.cand_z, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandL, nc, &d.cand_l, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandW, nc, &d.cand_w, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandH, nc, &d.cand_h, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandOrientation, nc, &d.cand_orientation, where));
  if (d.schema_version >= 2) {
    PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandSource, nc, &d.cand_source, where));
    for (int64_t i = 0; i < nc; ++i)
      if (d.cand_source[i] > static_cast<uint8_t>(CandidateSource::kProposer))
        return DataLoss(where + "candidate row " + std::to_string(i) + " has source " +
                        std::to_string(d.cand_source[i]) + " (known: 0 scheme, 1 proposer)");
  } else {  // version 1: every candidate came from the setting's scheme
    d.cand_source.assign(static_cast<size_t>(nc), static_cast<uint8_t>(CandidateSource::kScheme));
  }
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandSupport, nc, &d.cand_support, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandGap, nc, &d.cand_gap, where));

  const int64_t ne = rows[kEpisodes];
  std::vector<int64_t> ep_id;
  std::vector<uint64_t> ep_seed;
  std::vector<double> ep_util, ep_return;
  std::vector<int32_t> ep_packed;
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpEpisodeId, ne, &ep_id, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpSeed, ne, &ep_seed, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpUtilization, ne, &ep_util, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpNumPacked, ne, &ep_packed, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpReturn, ne, &ep_return, where));
  d.episodes.resize(ne);
  for (int64_t e = 0; e < ne; ++e)
    d.episodes[e] = {ep_id[e], ep_seed[e], ep_util[e], ep_packed[e], ep_return[e]};

  // The offsets must stay inside the pools (a reader indexes them without further checks).
  for (int64_t t = 0; t < n; ++t) {
    if (d.num_boxes[t] < 0 || d.box_begin[t] < 0 || d.box_begin[t] + d.num_boxes[t] > nb ||
        d.num_candidates[t] < 0 || d.cand_begin[t] < 0 ||
        d.cand_begin[t] + d.num_candidates[t] > nc)
      return DataLoss(where + "transition " + std::to_string(t) +
                      " points outside the box or candidate pool");
  }
  return d;
}

model::StateView ReplayData::View(int64_t t) const {
  model::StateView v;
  const int64_t b = box_begin[t], c = cand_begin[t];
  v.num_boxes = num_boxes[t];
  v.box_x = box_x.data() + b;
  v.box_y = box_y.data() + b;
  v.box_z = box_z.data() + b;
  v.box_l = box_l.data() + b;
  v.box_w = box_w.data() + b;
  v.box_h = box_h.data() + b;
  v.box_density = box_density.data() + b;
  v.num_candidates = num_candidates[t];
  v.cand_x = cand_x.data() + c;
  v.cand_y = cand_y.data() + c;
  v.cand_z = cand_z.data() + c;
  v.cand_l = cand_l.data() + c;
  v.cand_w = cand_w.data() + c;
  v.cand_h = cand_h.data() + c;
  v.cand_orientation = cand_orientation.data() + c;
  v.cand_source = cand_source.data() + c;
  v.cand_support = cand_support.data() + c;
  v.cand_gap = cand_gap.data() + c;
  v.item = item[t];
  return v;
}

// ---------------------------------------------------------------------------------------------
// Config and verification

StatusOr<Setting> SettingFromConfigJson(const std::string& config_json) {
  // Any writer's JSON (the trainer's TrainConfig, or a tool's own): only these fields are read.
  nlohmann::json config = nlohmann::json::parse(config_json, nullptr, /*allow_exceptions=*/false);
  if (config.is_discarded() || !config.is_object())
    return InvalidArgument("config JSON is not a JSON object");
  if (!config.contains("setting") || !config["setting"].is_string())
    return InvalidArgument("config JSON has no string field \"setting\"");
  std::vector<std::string> overrides;
  if (config.contains("overrides")) {
    const nlohmann::json& list = config["overrides"];
    if (!list.is_array())
      return InvalidArgument("config JSON field \"overrides\" is not a list of strings");
    for (const auto& o : list) {
      if (!o.is_string())
        return InvalidArgument("config JSON field \"overrides\" is not a list of strings");
      overrides.push_back(o.get<std::string>());
    }
  }
  std::string name = config["setting"].get<std::string>(), definition;
  if (config.contains("setting_definition") && config["setting_definition"].is_string())
    definition = config["setting_definition"].get<std::string>();
  if (definition.empty() && !RenamedPreset(name).empty()) name = RenamedPreset(name);
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, ResolveSetting(name, overrides));
  // The proposer's room beside the scheme's leaves, as model::ModelConfig::ResolveSetting.
  if (config.contains("diffusion_samples") && config["diffusion_samples"].is_number_integer())
    ReserveProposalRoom(config["diffusion_samples"].get<int32_t>(), &setting);
  if (!definition.empty() && definition != setting.Definition())
    return FailedPrecondition("config JSON: written on '" + definition + "', " + name +
                              " now resolves to '" + setting.Definition() +
                              "' (the preset changed meaning)");
  return setting;
}

}  // namespace packtree::train
