// The export bundle (docs/deploy_runtime.md): everything the robot runtime needs to decide as
// `packtree eval` does with a checkpoint, in one HDF5 file sealed by a SHA-256 trailer. The
// weights and their layout, the resolved setting (its definition and every key), the network's
// config, the proposals flag, and golden episodes (item sequences with eval's decisions) that the
// runtime replays when it opens the bundle.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree::deploy {

// The schema this build writes and reads (one version so far).
inline constexpr int kBundleSchemaVersion = 1;

// The trailer: the last kBundleTrailerBytes of every bundle are the magic "PKTRBNDL", the byte
// length N of the HDF5 part before it (uint64 LE), the SHA-256 of those N bytes (32 bytes) and
// the trailer version (uint32 LE). The HDF5 part is an ordinary HDF5 file (h5py reads it).
inline constexpr size_t kBundleTrailerBytes = 52;
inline constexpr uint32_t kBundleTrailerVersion = 1;

// One golden episode: the items in arrival order and the placements eval's RunEpisode made. Either
// every item was placed (placements.size() == items.size()) or the last item found the container
// full (placements.size() == items.size() - 1).
struct GoldenEpisode {
  uint64_t seed = 0;  // the episode seed (Runtime::Reset / pt_reset)
  ItemSequence items;
  std::vector<Box3> placements;
};

struct Bundle {
  std::string source;  // the checkpoint's file name (for people; not used)
  // The setting the episodes run on: its name, Setting::Definition() and every key as key=value
  // (SettingKeys), from which the runtime rebuilds it without the presets.
  std::string setting_name, setting_definition;
  std::vector<std::string> setting_keys;
  std::string model_json;  // the network's keys (model::ModelConfig) as a JSON object
  bool proposals = false;  // the denoiser's placements join the candidates (with a denoiser)
  std::vector<std::string> param_names;         // (k) tensor names in buffer order
  std::vector<int32_t> param_rows, param_cols;  // (k)
  std::vector<float> params;                    // (sum of rows * cols)
  std::vector<GoldenEpisode> golden;
};

// Every key of `setting` as key=value, in core/setting.h's ApplyOverride names, with values that
// read back exactly (floats with round-trip precision).
std::vector<std::string> SettingKeys(const Setting& setting);
// A Setting named `name` built from `keys` alone (every key, on a default Setting), validated.
StatusOr<Setting> SettingFromKeys(const std::string& name, const std::vector<std::string>& keys);

// SHA-256 (OpenSSL's EVP) of n bytes, and its lower-case hex form.
std::array<uint8_t, 32> Sha256(const void* data, size_t n);
std::string HexDigest(const std::array<uint8_t, 32>& digest);

// Builds the bundle of checkpoint `checkpoint_path` for `setting`: the weights, the network's
// config, the proposals flag as `packtree eval` sets it, and `golden_episodes` (>= 1) golden
// episodes: sequence k generated as eval does with --seed golden_seed, played by
// model::LoadNetworkPolicy through core's RunEpisode with the episode seed TestEpisodeSeed
// (golden_seed, k), so the goldens are eval's own decisions. notes (optional) receives
// LoadNetworkPolicy's notes (the setting differs from the training one, ...).
StatusOr<Bundle> BundleFromCheckpoint(const std::string& checkpoint_path, const Setting& setting,
                                      int golden_episodes, uint64_t golden_seed,
                                      std::vector<std::string>* notes = nullptr);

// Writes `bundle` to `path` atomically (a temporary file in the same folder, sealed, fsync'ed and
// renamed); the same Bundle gives the same bytes. Errors name the path.
Status WriteBundle(const std::string& path, const Bundle& bundle);

// Appends (or replaces) the trailer of an HDF5 file at `path`: for tools and tests that edit a
// bundle with the HDF5 API.
Status SealBundleFile(const std::string& path);

// Reads `path`: checks the trailer (length, SHA-256) before HDF5 parses a byte, then the format,
// the schema version and every field (present, of the right shape, consistent). One line naming
// the file and the reason on failure. sha256 (optional) receives the hex digest. It does not
// rebuild the setting or replay the goldens: Runtime::Open does.
StatusOr<Bundle> ReadBundle(const std::string& path, std::string* sha256 = nullptr);

}  // namespace packtree::deploy
