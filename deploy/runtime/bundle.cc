#include "deploy/runtime/bundle.h"

#include <hdf5.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <utility>

#include "core/environment.h"
#include "core/evaluate.h"
#include "core/random.h"
#include "model/checkpoint.h"
#include "model/internal/hdf5_util.h"
#include "model/model_spec.h"
#include "model/network_policy.h"

namespace packtree::deploy {
namespace {

using model::internal::GetLe;
using model::internal::Handle;
using model::internal::PutLe;
using model::internal::ReadWholeFile;

constexpr char kFormat[] = "packtree-bundle";
constexpr char kTrailerMagic[8] = {'P', 'K', 'T', 'R', 'B', 'N', 'D', 'L'};

std::string Format(const char* spec, double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, spec, v);
  return buf;
}

bool EndsInTrailer(const std::string& bytes) {
  return bytes.size() >= kBundleTrailerBytes &&
         std::memcmp(bytes.data() + bytes.size() - kBundleTrailerBytes, kTrailerMagic,
                     sizeof kTrailerMagic) == 0;
}

// Checks the trailer of `bytes` (the whole file): OK when the HDF5 part bytes[0, N) hashes to the
// stored SHA-256; *hdf5_bytes = N, *digest = that SHA-256.
Status CheckTrailer(const std::string& where, const std::string& bytes, size_t* hdf5_bytes,
                    std::array<uint8_t, 32>* digest) {
  if (!EndsInTrailer(bytes))
    return DataLoss(where + "no bundle trailer at the end (truncated, or not a packtree bundle)");
  const auto* t =
      reinterpret_cast<const unsigned char*>(bytes.data()) + bytes.size() - kBundleTrailerBytes;
  const uint64_t length = GetLe(t + 8, 8);
  const uint32_t version = static_cast<uint32_t>(GetLe(t + 48, 4));
  if (version != kBundleTrailerVersion)
    return FailedPrecondition(where + "bundle trailer version " + std::to_string(version) +
                              ", this runtime reads version " +
                              std::to_string(kBundleTrailerVersion));
  const size_t held = bytes.size() - kBundleTrailerBytes;
  if (length != held)
    return DataLoss(where + "the trailer records " + std::to_string(length) +
                    " bytes of HDF5 data, the file holds " + std::to_string(held) +
                    " (truncated or spliced)");
  *digest = Sha256(bytes.data(), held);
  if (std::memcmp(digest->data(), t + 16, 32) != 0) {
    std::array<uint8_t, 32> stored;
    std::memcpy(stored.data(), t + 16, 32);
    return DataLoss(where + "SHA-256 mismatch (stored " + HexDigest(stored).substr(0, 16) +
                    "..., computed " + HexDigest(*digest).substr(0, 16) +
                    "...): the file is damaged");
  }
  *hdf5_bytes = held;
  return Status::Ok();
}

// The golden episodes as flat columns (the file's layout).
struct GoldenColumns {
  std::vector<uint64_t> seeds;               // (G)
  std::vector<int32_t> item_counts, placed;  // (G)
  std::vector<int32_t> items;                // (3 * I) l, w, h of every item, episode by episode
  std::vector<float> densities;              // (I)
  std::vector<int32_t> placements;           // (6 * P) x, y, z, l, w, h
};

GoldenColumns Flatten(const std::vector<GoldenEpisode>& golden) {
  GoldenColumns c;
  for (const GoldenEpisode& g : golden) {
    c.seeds.push_back(g.seed);
    c.item_counts.push_back(static_cast<int32_t>(g.items.size()));
    c.placed.push_back(static_cast<int32_t>(g.placements.size()));
    for (const Item& it : g.items) {
      c.items.insert(c.items.end(), {it.size.l, it.size.w, it.size.h});
      c.densities.push_back(it.density);
    }
    for (const Box3& b : g.placements)
      c.placements.insert(c.placements.end(), {b.x, b.y, b.z, b.l, b.w, b.h});
  }
  return c;
}

// One episode's counts are consistent: every item placed, or all but the last.
bool GoldenCountsOk(int64_t items, int64_t placed) {
  return items >= 1 && (placed == items || placed == items - 1);
}

Status Unflatten(const std::string& where, const GoldenColumns& c,
                 std::vector<GoldenEpisode>* out) {
  const size_t g = c.seeds.size();
  if (g == 0) return DataLoss(where + "no golden episodes (golden_seeds is empty)");
  if (c.item_counts.size() != g || c.placed.size() != g)
    return DataLoss(where +
                    "golden_seeds, golden_item_counts and golden_placed_counts differ in "
                    "length");
  if (c.items.size() != 3 * c.densities.size())
    return DataLoss(where + "golden_items holds " + std::to_string(c.items.size()) +
                    " values for " + std::to_string(c.densities.size()) + " densities (3 each)");
  if (c.placements.size() % 6 != 0)
    return DataLoss(where + "golden_placements is not a list of 6-value placements");
  size_t item = 0, placement = 0;
  out->assign(g, {});
  for (size_t e = 0; e < g; ++e) {
    GoldenEpisode& ep = (*out)[e];
    ep.seed = c.seeds[e];
    if (!GoldenCountsOk(c.item_counts[e], c.placed[e]))
      return DataLoss(where + "golden episode " + std::to_string(e) + " has " +
                      std::to_string(c.item_counts[e]) + " items and " +
                      std::to_string(c.placed[e]) +
                      " placements (expected all, or all but the "
                      "last)");
    if (item + c.item_counts[e] > c.densities.size() ||
        6 * (placement + c.placed[e]) > c.placements.size())
      return DataLoss(where + "golden episode " + std::to_string(e) +
                      " runs past the end of golden_items or golden_placements");
    for (int32_t i = 0; i < c.item_counts[e]; ++i, ++item)
      ep.items.push_back(
          {{c.items[3 * item], c.items[3 * item + 1], c.items[3 * item + 2]}, c.densities[item]});
    for (int32_t i = 0; i < c.placed[e]; ++i, ++placement) {
      const int32_t* p = c.placements.data() + 6 * placement;
      ep.placements.push_back({p[0], p[1], p[2], p[3], p[4], p[5]});
    }
  }
  if (item != c.densities.size() || 6 * placement != c.placements.size())
    return DataLoss(where +
                    "golden_items or golden_placements hold more than the episodes' counts");
  return Status::Ok();
}

Status CheckShapes(const std::string& where, const Bundle& b, StatusCode code) {
  const size_t k = b.param_names.size();
  if (b.param_rows.size() != k || b.param_cols.size() != k)
    return Status(code, where + "param_names, param_rows and param_cols differ in length");
  int64_t total = 0;
  for (size_t i = 0; i < k; ++i) {
    if (b.param_rows[i] < 0 || b.param_cols[i] < 0)
      return Status(code, where + "tensor '" + b.param_names[i] + "' has a negative shape");
    total += int64_t{b.param_rows[i]} * b.param_cols[i];
  }
  if (total != static_cast<int64_t>(b.params.size()))
    return Status(code, where + "the shapes cover " + std::to_string(total) +
                            " parameters, params holds " + std::to_string(b.params.size()));
  return Status::Ok();
}

}  // namespace

std::array<uint8_t, 32> Sha256(const void* data, size_t n) {
  std::array<uint8_t, 32> digest{};
  unsigned int length = 0;
  const int ok = EVP_Digest(data, n, digest.data(), &length, EVP_sha256(), nullptr);
  PACKTREE_CHECK(ok == 1 && length == digest.size());
  return digest;
}

std::string HexDigest(const std::array<uint8_t, 32>& digest) {
  static const char kHex[] = "0123456789abcdef";
  std::string s;
  for (uint8_t b : digest) {
    s.push_back(kHex[b >> 4]);
    s.push_back(kHex[b & 15]);
  }
  return s;
}

std::vector<std::string> SettingKeys(const Setting& s) {
  const auto i = [](int64_t v) { return std::to_string(v); };
  return {
      "bin=" + i(s.bin.l) + "x" + i(s.bin.w) + "x" + i(s.bin.h),
      "orientations=" + i(s.orientation_count),
      std::string("stability=") + ToString(s.stability),
      std::string("scheme=") + ToString(s.scheme),
      std::string("items.kind=") + ToString(s.items.kind),
      "items.side_min=" + i(s.items.side_min),
      "items.side_max=" + i(s.items.side_max),
      "items.side_step=" + i(s.items.side_step),
      "items.height_step=" + i(s.items.height_step),
      "items.sequence_length=" + i(s.items.sequence_length),
      std::string("items.density_kind=") +
          (s.items.density_kind == DensityKind::kConstant ? "constant" : "uniform01"),
      "items.density=" + Format("%.9g", s.items.density),
      "capacity.max_items=" + i(s.capacity.max_items),
      "capacity.max_ems=" + i(s.capacity.max_ems),
      "capacity.max_candidates=" + i(s.capacity.max_candidates),
      "capacity.max_proposals=" + i(s.capacity.max_proposals),
      "capacity.max_anchors=" + i(s.capacity.max_anchors),
      "capacity.max_supporters=" + i(s.capacity.max_supporters),
      "capacity.max_support_edges=" + i(s.capacity.max_support_edges),
      "reward.alpha=" + Format("%.17g", s.reward.alpha),
      "reward.beta=" + Format("%.17g", s.reward.beta),
      "fc_stride=" + i(s.fc_stride),
      std::string("fc_range=") + (s.fc_range == FcRange::kFull ? "full" : "reference"),
      "gripper.fingers=" + i(s.gripper.fingers),
      "gripper.finger_width=" + i(s.gripper.finger_width),
      "gripper.grip_depth=" + i(s.gripper.grip_depth),
      std::string("gripper.walls=") + (s.gripper.walls ? "1" : "0"),
  };
}

StatusOr<Setting> SettingFromKeys(const std::string& name, const std::vector<std::string>& keys) {
  Setting s;
  s.name = name;
  for (const std::string& kv : keys) PACKTREE_RETURN_IF_ERROR(ApplyOverride(s, kv));
  PACKTREE_RETURN_IF_ERROR(s.Validate());
  return s;
}

StatusOr<Bundle> BundleFromCheckpoint(const std::string& path, const Setting& setting,
                                      int golden_episodes, uint64_t golden_seed,
                                      std::vector<std::string>* notes) {
  if (golden_episodes < 1)
    return InvalidArgument("golden episodes: " + std::to_string(golden_episodes) +
                           " (a bundle needs at least one)");
  PACKTREE_ASSIGN_OR_RETURN(model::Checkpoint ckpt, model::LoadCheckpoint(path));
  PACKTREE_ASSIGN_OR_RETURN(model::ModelConfig config,
                            model::ModelConfig::FromJson(ckpt.config_json, path));
  // The policy eval runs (it also checks that the network of the config fits the parameters).
  PACKTREE_ASSIGN_OR_RETURN(std::unique_ptr<Policy> policy,
                            model::LoadNetworkPolicy(path, setting, notes));

  Bundle b;
  const size_t slash = path.find_last_of('/');
  b.source = slash == std::string::npos ? path : path.substr(slash + 1);
  b.setting_name = setting.name;
  b.setting_definition = setting.Definition();
  b.setting_keys = SettingKeys(setting);
  nlohmann::json j = nlohmann::json::object();
  ForEachModelConfigField(config, [&](const char* key, const auto& field) { j[key] = field; });
  b.model_json = j.dump();
  // As LoadNetworkPolicy and NetworkPolicy decide it (diffusion_samples > 0: a denoiser).
  b.proposals = config.diffusion_samples > 0 && ckpt.proposals_from_update >= 0;
  b.param_names = std::move(ckpt.param_names);
  b.param_rows = std::move(ckpt.param_rows);
  b.param_cols = std::move(ckpt.param_cols);
  b.params = std::move(ckpt.params);

  Environment env(setting);
  for (int k = 0; k < golden_episodes; ++k) {
    PACKTREE_ASSIGN_OR_RETURN(ItemSequence items, GenerateSequence(setting, golden_seed, k));
    GoldenEpisode g;
    g.seed = TestEpisodeSeed(golden_seed, k);
    PACKTREE_ASSIGN_OR_RETURN(EpisodeResult r, RunEpisode(env, *policy, items, g.seed, true));
    g.placements = std::move(r.placements);
    items.resize(std::min(items.size(), g.placements.size() + 1));  // up to the full container
    g.items = std::move(items);
    b.golden.push_back(std::move(g));
  }
  return b;
}

Status SealBundleFile(const std::string& path) {
  return model::internal::ReplaceTrailer(
      path, "bundle " + path + ": ", kTrailerMagic, kBundleTrailerBytes,
      [](const char* data, size_t length, unsigned char* trailer) {
        const std::array<uint8_t, 32> digest = Sha256(data, length);
        std::memcpy(trailer + 16, digest.data(), digest.size());
        PutLe(trailer + 48, kBundleTrailerVersion, 4);
      });
}

Status WriteBundle(const std::string& path, const Bundle& b) {
  model::internal::SilenceHdf5Errors();
  const std::string where = "bundle " + path + ": ";
  PACKTREE_RETURN_IF_ERROR(CheckShapes(where, b, StatusCode::kInvalidArgument));
  for (size_t e = 0; e < b.golden.size(); ++e)
    if (!GoldenCountsOk(static_cast<int64_t>(b.golden[e].items.size()),
                        static_cast<int64_t>(b.golden[e].placements.size())))
      return InvalidArgument(where + "golden episode " + std::to_string(e) +
                             ": placements must cover every item, or all but the last");
  const GoldenColumns c = Flatten(b.golden);
  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  bool ok;
  {
    model::internal::ReproducibleFile f = model::internal::CreateReproducibleFile(temp);
    Handle& file = f.file;
    if (!file.valid()) return IoError(where + "cannot create " + temp);
    model::internal::Hdf5Writer w{file.get(), f.dcpl.get()};
    w.StringAttribute("format", kFormat);
    const int32_t schema = kBundleSchemaVersion, proposals = b.proposals ? 1 : 0;
    w.Attribute("schema_version", H5T_STD_I32LE, H5T_NATIVE_INT32, &schema);
    w.StringAttribute("source", b.source);
    w.StringAttribute("setting_name", b.setting_name);
    w.StringAttribute("setting_definition", b.setting_definition);
    w.Strings("setting_keys", b.setting_keys);
    w.StringAttribute("model_json", b.model_json);
    w.Attribute("proposals", H5T_STD_I32LE, H5T_NATIVE_INT32, &proposals);
    w.Strings("param_names", b.param_names);
    w.Dataset("param_rows", H5T_STD_I32LE, H5T_NATIVE_INT32, b.param_rows.data(),
              b.param_rows.size());
    w.Dataset("param_cols", H5T_STD_I32LE, H5T_NATIVE_INT32, b.param_cols.data(),
              b.param_cols.size());
    w.Dataset("params", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, b.params.data(), b.params.size());
    w.Dataset("golden_seeds", H5T_STD_U64LE, H5T_NATIVE_UINT64, c.seeds.data(), c.seeds.size());
    w.Dataset("golden_item_counts", H5T_STD_I32LE, H5T_NATIVE_INT32, c.item_counts.data(),
              c.item_counts.size());
    w.Dataset("golden_placed_counts", H5T_STD_I32LE, H5T_NATIVE_INT32, c.placed.data(),
              c.placed.size());
    w.Dataset("golden_items", H5T_STD_I32LE, H5T_NATIVE_INT32, c.items.data(), c.items.size());
    w.Dataset("golden_densities", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, c.densities.data(),
              c.densities.size());
    w.Dataset("golden_placements", H5T_STD_I32LE, H5T_NATIVE_INT32, c.placements.data(),
              c.placements.size());
    ok = w.ok && file.Close() >= 0;
  }
  if (ok) ok = SealBundleFile(temp).ok();
  if (!model::internal::CommitTemporaryFile(ok, temp, path))
    return IoError(where + "cannot write (disk full or folder not writable?)");
  return Status::Ok();
}

StatusOr<Bundle> ReadBundle(const std::string& path, std::string* sha256) {
  model::internal::SilenceHdf5Errors();
  const std::string where = "bundle " + path + ": ";
  if (!model::internal::FileExists(path)) return NotFound(where + "no such file");
  std::string bytes;
  if (!ReadWholeFile(path, &bytes)) return IoError(where + "cannot read the file");
  size_t n = 0;
  std::array<uint8_t, 32> digest;
  PACKTREE_RETURN_IF_ERROR(CheckTrailer(where, bytes, &n, &digest));
  if (sha256) *sha256 = HexDigest(digest);
  // HDF5 parses the verified bytes themselves (a file image in memory), not the file again.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (H5Pset_fapl_core(fapl.get(), 1 << 16, 0) < 0 ||
      H5Pset_file_image(fapl.get(), bytes.data(), n) < 0)
    return IoError(where + "cannot set up HDF5's in-memory file");
  // The core driver refuses a name that exists on disk; below a regular file none can.
  const std::string image_name = path + "/in-memory-image";
  Handle file(H5Fopen(image_name.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose);
  if (!file.valid()) return DataLoss(where + "not a readable HDF5 file");
  model::internal::Hdf5Reader r{file.get(), where, Status::Ok()};
  r.file_bytes = n;
  std::string format;
  if (!r.StringAttribute("format", &format) || format != kFormat)
    return InvalidArgument(where + "not a packtree bundle (attribute format is not '" + kFormat +
                           "')");
  int32_t schema = 0;
  r.Attribute("schema_version", H5T_NATIVE_INT32, &schema);
  if (!r.status.ok()) return r.status;
  if (schema != kBundleSchemaVersion)
    return FailedPrecondition(where + "schema version " + std::to_string(schema) +
                              ", this runtime reads version " +
                              std::to_string(kBundleSchemaVersion));
  Bundle b;
  int32_t proposals = 0;
  GoldenColumns c;
  r.StringAttribute("source", &b.source);
  r.StringAttribute("setting_name", &b.setting_name);
  r.StringAttribute("setting_definition", &b.setting_definition);
  r.Strings("setting_keys", &b.setting_keys);
  r.StringAttribute("model_json", &b.model_json);
  r.Attribute("proposals", H5T_NATIVE_INT32, &proposals);
  r.Strings("param_names", &b.param_names);
  r.Dataset("param_rows", H5T_NATIVE_INT32, &b.param_rows);
  r.Dataset("param_cols", H5T_NATIVE_INT32, &b.param_cols);
  r.Dataset("params", H5T_NATIVE_FLOAT, &b.params);
  r.Dataset("golden_seeds", H5T_NATIVE_UINT64, &c.seeds);
  r.Dataset("golden_item_counts", H5T_NATIVE_INT32, &c.item_counts);
  r.Dataset("golden_placed_counts", H5T_NATIVE_INT32, &c.placed);
  r.Dataset("golden_items", H5T_NATIVE_INT32, &c.items);
  r.Dataset("golden_densities", H5T_NATIVE_FLOAT, &c.densities);
  r.Dataset("golden_placements", H5T_NATIVE_INT32, &c.placements);
  if (!r.status.ok()) return r.status;
  if (proposals != 0 && proposals != 1)
    return DataLoss(where + "attribute proposals is " + std::to_string(proposals) +
                    " (expected 0 or 1)");
  b.proposals = proposals == 1;
  PACKTREE_RETURN_IF_ERROR(CheckShapes(where, b, StatusCode::kDataLoss));
  PACKTREE_RETURN_IF_ERROR(Unflatten(where, c, &b.golden));
  return b;
}

}  // namespace packtree::deploy
