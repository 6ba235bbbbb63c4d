// Setting: the read-only description of one packing problem (bin, orientations, stability rule,
// item source, candidate scheme, capacities, reward). Every episode of a run shares one Setting.
// Named presets (pct-s1, pct-s2, ...) are the ones every results table uses; see docs/settings.md.
#pragma once
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/status.h"

namespace packtree {

enum class StabilityRule { kNone, kZhaoArea, kPctMassflow, kComHull };
// kNone: no scheme leaves at all (the diffusion-only arm: every leaf is a proposal, and the
// episode ends at the first item with no admitted placement, Environment::EndWithoutLeaves).
enum class CandidateScheme { kEms, kEv, kEp, kCp, kFc, kNone };
// The FC scheme's grid: every position of every orientation (kFull), or the PCT reference's grid
// heuristics' loop (kReference: x < L - l and y < W - w with the item's unrotated l and w for every
// orientation, so never flush with the right and back walls; docs/candidates.md).
enum class FcRange { kFull, kReference };
// Exclusive end of the FC grid along one axis (bin side `bin`) for the oriented side `d` of an
// item whose unrotated side is `item`: every position, or the reference's range(bin - item).
inline int32_t FcGridEnd(FcRange range, int32_t bin, int32_t d, int32_t item) {
  const int32_t all = bin - d + 1;
  return range == FcRange::kReference ? std::min(all, bin - item) : all;
}
enum class ItemSourceKind {
  kUniformSet,  // uniform over the discrete types {side_min..side_max}^3
  kContinuous,  // each side uniform in [side_min, side_max] units (optionally height quantized)
  kCut1,        // the bin cut into items, ordered by bottom z
  kCut2,        // the bin cut into items, ordered by stacking dependency
  kFile,        // sequences read from a CSV file
};
enum class DensityKind { kConstant, kUniform01 };  // constant `density`, or U(0, 1]

const char* ToString(StabilityRule r);
const char* ToString(CandidateScheme s);
const char* ToString(ItemSourceKind k);
StatusOr<StabilityRule> ParseStabilityRule(const std::string& name);
StatusOr<CandidateScheme> ParseCandidateScheme(const std::string& name);
StatusOr<ItemSourceKind> ParseItemSourceKind(const std::string& name);

struct ItemSourceSpec {
  ItemSourceKind kind = ItemSourceKind::kUniformSet;
  int32_t side_min = 1;     // smallest item side in bin units
  int32_t side_max = 5;     // largest item side in bin units
  int32_t height_step = 0;  // kContinuous: heights are multiples of this (0: any integer)
  // Generated sides take the values side_min, side_min + side_step, ..., side_max (1: every
  // integer); side_max - side_min must be a multiple of it. Not with height_step or the cuts.
  int32_t side_step = 1;
  DensityKind density_kind = DensityKind::kConstant;
  float density = 1.0f;           // kConstant
  int32_t sequence_length = 150;  // generated sequences (kUniformSet, kContinuous)
  std::string file;               // kFile: path of a sequence CSV
};

// A two-finger gripper placing top-down (the robot cell, docs/deploy.md): a placement is
// admissible only if along x or along y the fingers have room on both sides of the box at the
// release: a strip `fingers` units wide beside each side, `finger_width` units across (centred on
// the box), whose tops are at least `grip_depth` units below the box's top (the fingers hold the
// box that far down; in the cell, grasp depth less release height plus clearance, rounded up to
// units), and inside the bin if `walls`. fingers = 0: off.
struct GripperRule {
  int32_t fingers = 0;
  int32_t finger_width = 1;
  int32_t grip_depth = 1;
  bool walls = false;
  bool on() const { return fingers > 0; }
};

struct Capacities {
  int32_t max_items = 128;       // placed boxes per episode
  int32_t max_ems = 256;         // empty maximal spaces kept per episode
  int32_t max_candidates = 100;  // leaf nodes kept per state (the paper's interception cap)
  // Extra leaves per state for explicit placements admitted after the scheme's (the diffusion
  // proposer's); the scheme never uses them, so proposals never push scheme leaves out.
  int32_t max_proposals = 0;
  int32_t max_anchors = 65536;      // raw candidate anchors examined per step (workspace)
  int32_t max_supporters = 64;      // boxes one box may rest on (pct-massflow, com-hull)
  int32_t max_support_edges = 512;  // support-graph edges per episode (pct-massflow only)

  // Leaves of one state: the scheme's and the proposals' (every candidate array is sized so).
  int32_t max_leaves() const { return max_candidates + max_proposals; }
};

struct RewardWeights {
  double alpha = 10.0;  // weight of S_p, the placed volume / bin volume
  double beta = 0.0;    // weight of S_w, the volume made unreachable below the item / bin volume
};

struct Setting {
  std::string name = "custom";
  Size3 bin{10, 10, 10};
  int orientation_count = 2;  // 1, 2 or 6
  StabilityRule stability = StabilityRule::kPctMassflow;
  CandidateScheme scheme = CandidateScheme::kEms;
  ItemSourceSpec items;
  Capacities capacity;
  RewardWeights reward;
  int32_t fc_stride = 1;  // FC scheme: grid step in bin units
  FcRange fc_range = FcRange::kFull;
  GripperRule gripper;

  int64_t BinVolume() const { return bin.Volume(); }
  // Smallest side any item of this setting can have (EMS smaller than this are dropped).
  int32_t MinItemSide() const { return items.side_min; }
  // Validates every field; the message names the field.
  Status Validate() const;
  // A one-line human summary: the name, Definition() and the leaf cap.
  std::string Describe() const;
  // What a policy trained on this setting learned from: bin, orientations, stability, scheme and
  // item source, without the name and the capacities. Checkpoints keep it, so a preset whose
  // meaning changed, or an override at evaluation, is reported (docs/settings.md).
  std::string Definition() const;
};

// The named presets of docs/settings.md ("pct-s1", "zhao-cut2-o1", ...).
StatusOr<Setting> NamedSetting(const std::string& name);
std::vector<std::string> NamedSettingNames();

// Applies one `key=value` override (e.g. "scheme=ev", "capacity.max_candidates=200",
// "stability=none", "orientations=6"). The message names the key on error. Checks the value
// itself only; call Setting::Validate after the last override (so the order of overrides such
// as items.side_min and items.side_max does not matter).
Status ApplyOverride(Setting& setting, const std::string& key_value);

// The present name of a preset that was renamed (seed-e1 -> seed-c1, seed-e2 -> seed-c2), for
// files written before their setting_definition was recorded; "" for any other name.
std::string RenamedPreset(const std::string& old_name);

// The named preset with `overrides` (key=value) applied in order, validated: the one resolution
// rule of the CLI, TrainConfig and the replay reader.
StatusOr<Setting> ResolveSetting(const std::string& name,
                                 const std::vector<std::string>& overrides);

}  // namespace packtree
