#include "core/setting.h"

#include <charconv>
#include <sstream>

namespace packtree {

const char* ToString(StabilityRule r) {
  switch (r) {
    case StabilityRule::kNone:
      return "none";
    case StabilityRule::kZhaoArea:
      return "zhao-area";
    case StabilityRule::kPctMassflow:
      return "pct-massflow";
    case StabilityRule::kComHull:
      return "com-hull";
  }
  return "?";
}

const char* ToString(CandidateScheme s) {
  switch (s) {
    case CandidateScheme::kEms:
      return "ems";
    case CandidateScheme::kEv:
      return "ev";
    case CandidateScheme::kEp:
      return "ep";
    case CandidateScheme::kCp:
      return "cp";
    case CandidateScheme::kFc:
      return "fc";
    case CandidateScheme::kNone:
      return "none";
  }
  return "?";
}

const char* ToString(ItemSourceKind k) {
  switch (k) {
    case ItemSourceKind::kUniformSet:
      return "uniform-set";
    case ItemSourceKind::kContinuous:
      return "continuous";
    case ItemSourceKind::kCut1:
      return "cut1";
    case ItemSourceKind::kCut2:
      return "cut2";
    case ItemSourceKind::kFile:
      return "file";
  }
  return "?";
}

StatusOr<StabilityRule> ParseStabilityRule(const std::string& name) {
  for (auto r : {StabilityRule::kNone, StabilityRule::kZhaoArea, StabilityRule::kPctMassflow,
                 StabilityRule::kComHull})
    if (name == ToString(r)) return r;
  return InvalidArgument("unknown stability rule '" + name +
                         "' (expected none, zhao-area, pct-massflow or com-hull)");
}

StatusOr<CandidateScheme> ParseCandidateScheme(const std::string& name) {
  for (auto s : {CandidateScheme::kEms, CandidateScheme::kEv, CandidateScheme::kEp,
                 CandidateScheme::kCp, CandidateScheme::kFc, CandidateScheme::kNone})
    if (name == ToString(s)) return s;
  return InvalidArgument("unknown candidate scheme '" + name +
                         "' (expected ems, ev, ep, cp, fc or none)");
}

StatusOr<ItemSourceKind> ParseItemSourceKind(const std::string& name) {
  for (auto k : {ItemSourceKind::kUniformSet, ItemSourceKind::kContinuous, ItemSourceKind::kCut1,
                 ItemSourceKind::kCut2, ItemSourceKind::kFile})
    if (name == ToString(k)) return k;
  return InvalidArgument("unknown item source '" + name +
                         "' (expected uniform-set, continuous, cut1, cut2 or file)");
}

Status Setting::Validate() const {
  auto bad = [&](const std::string& field, const std::string& why) {
    return InvalidArgument("setting '" + name + "': field '" + field + "' " + why);
  };
  if (bin.l <= 0 || bin.w <= 0 || bin.h <= 0) return bad("bin", "must have positive sides");
  if (bin.l > (1 << 20) || bin.w > (1 << 20) || bin.h > (1 << 20))
    return bad("bin", "sides must be at most 2^20 units");
  if (orientation_count != 1 && orientation_count != 2 && orientation_count != 6)
    return bad("orientations", "must be 1, 2 or 6");
  if (items.side_min <= 0) return bad("items.side_min", "must be positive");
  if (items.side_max < items.side_min) return bad("items.side_max", "must be >= items.side_min");
  if (items.height_step < 0) return bad("items.height_step", "must be >= 0");
  if (items.side_step <= 0) return bad("items.side_step", "must be positive");
  if (items.side_step > 1) {
    if ((items.side_max - items.side_min) % items.side_step != 0)
      return bad("items.side_step", "must divide side_max - side_min (" +
                                        std::to_string(items.side_max - items.side_min) + ")");
    if (items.height_step > 0) return bad("items.side_step", "cannot be combined with height_step");
    if (items.kind == ItemSourceKind::kCut1 || items.kind == ItemSourceKind::kCut2)
      return bad("items.side_step", "applies to generated sequences, not to the cut generators");
  }
  if (items.sequence_length <= 0) return bad("items.sequence_length", "must be positive");
  if (items.density_kind == DensityKind::kConstant && !(items.density > 0.0f))
    return bad("items.density", "must be positive");
  if ((items.kind == ItemSourceKind::kCut1 || items.kind == ItemSourceKind::kCut2) &&
      items.side_max < 2 * items.side_min - 1)
    return bad("items.side_max", "must be >= 2 * side_min - 1 for the cut generators");
  if (capacity.max_items <= 0) return bad("capacity.max_items", "must be positive");
  if (capacity.max_ems <= 0) return bad("capacity.max_ems", "must be positive");
  if (capacity.max_candidates <= 0) return bad("capacity.max_candidates", "must be positive");
  if (capacity.max_proposals < 0) return bad("capacity.max_proposals", "must be >= 0");
  if (capacity.max_anchors <= 0) return bad("capacity.max_anchors", "must be positive");
  if (capacity.max_supporters <= 0) return bad("capacity.max_supporters", "must be positive");
  {
    // Boxes resting under one footprint: at most (side_max / side_min + 2)^2.
    const int64_t per_axis = items.side_max / items.side_min + 2;
    if (capacity.max_supporters < per_axis * per_axis)
      return bad("capacity.max_supporters",
                 "must be at least " + std::to_string(per_axis * per_axis) +
                     " for items with sides " + std::to_string(items.side_min) + ".." +
                     std::to_string(items.side_max));
  }
  if (capacity.max_support_edges <= 0) return bad("capacity.max_support_edges", "must be positive");
  if (fc_stride <= 0) return bad("fc_stride", "must be positive");
  if (gripper.fingers < 0) return bad("gripper.fingers", "must be >= 0");
  if (gripper.finger_width < 1) return bad("gripper.finger_width", "must be >= 1");
  if (gripper.grip_depth < 0) return bad("gripper.grip_depth", "must be >= 0");
  if (gripper.on() && orientation_count > 2)
    return bad("gripper.fingers", "a top-down two-finger grasp realises at most 2 orientations");
  return Status::Ok();
}

std::string Setting::Definition() const {
  std::ostringstream os;
  os << "bin " << bin.l << "x" << bin.w << "x" << bin.h << ", " << orientation_count
     << " orientations, stability " << ToString(stability) << ", scheme " << ToString(scheme)
     << ", items " << ToString(items.kind) << " sides " << items.side_min << ".." << items.side_max;
  if (items.side_step > 1) os << " step " << items.side_step;
  // CUT-1's tie order changed on 2026-12-18 (from (z, y, x) to random); the definition says so,
  // so a checkpoint trained on the old order reports it (docs/settings.md).
  if (items.kind == ItemSourceKind::kCut1) os << " (z ties random)";
  if (items.height_step > 0) os << " (heights step " << items.height_step << ")";
  if (items.density_kind == DensityKind::kUniform01) os << ", density U(0,1]";
  if (scheme == CandidateScheme::kFc && fc_range == FcRange::kReference)
    os << " (reference fc range)";
  if (gripper.on())
    os << ", gripper fingers " << gripper.fingers << " width " << gripper.finger_width << " depth "
       << gripper.grip_depth << (gripper.walls ? " walls" : "");
  return os.str();
}

std::string Setting::Describe() const {
  return name + ": " + Definition() + ", leaf cap " + std::to_string(capacity.max_candidates);
}

namespace {

// A cubic bin of side `bin`, items of `kind` with sides in [side_min, side_max], the EMS scheme.
Setting Preset(const std::string& name, int32_t bin, int orientations, StabilityRule rule,
               ItemSourceKind kind, int32_t side_min, int32_t side_max, int32_t length) {
  Setting s;
  s.name = name;
  s.bin = {bin, bin, bin};
  s.orientation_count = orientations;
  s.stability = rule;
  s.items.kind = kind;
  s.items.side_min = side_min;
  s.items.side_max = side_max;
  s.items.sequence_length = length;
  if (bin > 10) s.capacity.max_ems = 1024;  // large bins fragment into more spaces than 10^3 ones
  return s;
}

Setting Discrete10(const std::string& name, int orientations, StabilityRule rule) {
  return Preset(name, 10, orientations, rule, ItemSourceKind::kUniformSet, 1, 5, 150);
}

Setting Continuous1000(const std::string& name, int orientations, StabilityRule rule) {
  Setting s = Preset(name, 1000, orientations, rule, ItemSourceKind::kContinuous, 100, 500, 150);
  s.fc_stride = 10;
  return s;
}

Setting Zhao(const std::string& name, ItemSourceKind kind, int orientations) {
  return Preset(name, 10, orientations, StabilityRule::kZhaoArea, kind, 2, 5, 100);
}

// The seed paper's Table 1 environment: a 100^3 bin, sides uniform over {10, 20, 30, 40, 50}
// (PCT's discrete item set scaled by ten, the reading that reproduces the paper's heuristic rows).
Setting SeedTable1(const std::string& name, int orientations, StabilityRule rule) {
  Setting s = Preset(name, 100, orientations, rule, ItemSourceKind::kUniformSet, 10, 50, 150);
  s.items.side_step = 10;
  return s;
}

// Our first reading of the seed paper (integer sides uniform in [10, 50]); named seed-e1/e2
// until the Table 1 environment took those names.
Setting SeedContinuous(const std::string& name, int orientations) {
  return Preset(name, 100, orientations, StabilityRule::kPctMassflow, ItemSourceKind::kContinuous,
                10, 50, 150);
}

std::vector<Setting> AllPresets() {
  std::vector<Setting> all;
  all.push_back(Discrete10("pct-s1", 2, StabilityRule::kPctMassflow));
  all.push_back(Discrete10("pct-s2", 6, StabilityRule::kNone));
  Setting s3 = Discrete10("pct-s3", 2, StabilityRule::kPctMassflow);
  s3.items.density_kind = DensityKind::kUniform01;
  all.push_back(s3);
  Setting c1 = Continuous1000("pct-c1", 2, StabilityRule::kPctMassflow);
  c1.items.height_step = 100;
  all.push_back(c1);
  all.push_back(Continuous1000("pct-c2", 6, StabilityRule::kNone));
  for (int o : {2, 1, 6}) {
    const std::string suffix = o == 2 ? "" : "-o" + std::to_string(o);
    all.push_back(Zhao("zhao-rs" + suffix, ItemSourceKind::kUniformSet, o));
    all.push_back(Zhao("zhao-cut1" + suffix, ItemSourceKind::kCut1, o));
    all.push_back(Zhao("zhao-cut2" + suffix, ItemSourceKind::kCut2, o));
  }
  all.push_back(SeedTable1("seed-e1", 2, StabilityRule::kPctMassflow));
  all.push_back(SeedTable1("seed-e2", 6, StabilityRule::kNone));
  all.push_back(SeedContinuous("seed-c1", 2));
  all.push_back(SeedContinuous("seed-c2", 6));
  // The robot cell's setting: pct-s1 with room for a two-finger gripper beside every box (the
  // default cell config: 20 mm units, 8 mm fingers, 5 mm release gap; docs/deploy.md).
  Setting cell = Discrete10("cell-s1", 2, StabilityRule::kPctMassflow);
  cell.gripper.fingers = 1;
  all.push_back(cell);
  return all;
}

StatusOr<int64_t> ParseInt(const std::string& key, const std::string& v) {
  int64_t out = 0;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc() || p != v.data() + v.size())
    return InvalidArgument("override '" + key + "': '" + v + "' is not an integer");
  return out;
}

StatusOr<double> ParseDouble(const std::string& key, const std::string& v) {
  try {
    size_t used = 0;
    double d = std::stod(v, &used);
    if (used == v.size()) return d;
  } catch (...) {
  }
  return InvalidArgument("override '" + key + "': '" + v + "' is not a number");
}

}  // namespace

std::vector<std::string> NamedSettingNames() {
  std::vector<std::string> names;
  for (const auto& s : AllPresets()) names.push_back(s.name);
  return names;
}

StatusOr<Setting> NamedSetting(const std::string& name) {
  for (auto& s : AllPresets())
    if (s.name == name) return s;
  std::string list;
  for (const auto& n : NamedSettingNames()) list += (list.empty() ? "" : ", ") + n;
  return NotFound("unknown setting '" + name + "' (known: " + list + ")");
}

Status ApplyOverride(Setting& s, const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    return InvalidArgument("override '" + kv + "' must have the form key=value");
  const std::string key = kv.substr(0, eq), v = kv.substr(eq + 1);
  auto set_int = [&](int32_t& field, int64_t lo) -> Status {
    PACKTREE_ASSIGN_OR_RETURN(int64_t x, ParseInt(key, v));
    if (x < lo || x > (int64_t{1} << 30))
      return InvalidArgument("override '" + key + "': " + v + " is out of range");
    field = static_cast<int32_t>(x);
    return Status::Ok();
  };
  if (key == "scheme") {
    PACKTREE_ASSIGN_OR_RETURN(s.scheme, ParseCandidateScheme(v));
  } else if (key == "stability") {
    PACKTREE_ASSIGN_OR_RETURN(s.stability, ParseStabilityRule(v));
  } else if (key == "orientations") {
    int32_t o = 0;
    PACKTREE_RETURN_IF_ERROR(set_int(o, 1));
    if (o != 1 && o != 2 && o != 6)
      return InvalidArgument("override 'orientations': must be 1, 2 or 6, found " + v);
    s.orientation_count = o;
  } else if (key == "bin") {  // e.g. bin=20x20x20
    int32_t d[3];
    size_t start = 0;
    for (int i = 0; i < 3; ++i) {
      size_t end = i < 2 ? v.find('x', start) : v.size();
      if (end == std::string::npos) return InvalidArgument("override 'bin': expected LxWxH");
      PACKTREE_ASSIGN_OR_RETURN(int64_t x, ParseInt(key, v.substr(start, end - start)));
      d[i] = static_cast<int32_t>(x);
      start = end + 1;
    }
    s.bin = {d[0], d[1], d[2]};
  } else if (key == "items.kind") {
    PACKTREE_ASSIGN_OR_RETURN(s.items.kind, ParseItemSourceKind(v));
  } else if (key == "items.side_min") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.items.side_min, 1));
  } else if (key == "items.side_max") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.items.side_max, 1));
  } else if (key == "items.side_step") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.items.side_step, 1));
  } else if (key == "items.height_step") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.items.height_step, 0));
  } else if (key == "items.sequence_length") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.items.sequence_length, 1));
  } else if (key == "items.density") {
    PACKTREE_ASSIGN_OR_RETURN(double d, ParseDouble(key, v));
    s.items.density = static_cast<float>(d);
  } else if (key == "items.density_kind") {
    if (v == "constant")
      s.items.density_kind = DensityKind::kConstant;
    else if (v == "uniform01")
      s.items.density_kind = DensityKind::kUniform01;
    else
      return InvalidArgument("override 'items.density_kind': expected constant or uniform01");
  } else if (key == "capacity.max_items") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_items, 1));
  } else if (key == "capacity.max_ems") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_ems, 1));
  } else if (key == "capacity.max_candidates") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_candidates, 1));
  } else if (key == "capacity.max_proposals") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_proposals, 0));
  } else if (key == "capacity.max_anchors") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_anchors, 1));
  } else if (key == "capacity.max_supporters") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_supporters, 1));
  } else if (key == "capacity.max_support_edges") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.capacity.max_support_edges, 1));
  } else if (key == "reward.alpha") {
    PACKTREE_ASSIGN_OR_RETURN(s.reward.alpha, ParseDouble(key, v));
  } else if (key == "reward.beta") {
    PACKTREE_ASSIGN_OR_RETURN(s.reward.beta, ParseDouble(key, v));
  } else if (key == "fc_stride") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.fc_stride, 1));
  } else if (key == "fc_range") {
    if (v == "full")
      s.fc_range = FcRange::kFull;
    else if (v == "reference")
      s.fc_range = FcRange::kReference;
    else
      return InvalidArgument("override 'fc_range': expected full or reference, found '" + v + "'");
  } else if (key == "gripper.fingers") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.gripper.fingers, 0));
  } else if (key == "gripper.finger_width") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.gripper.finger_width, 1));
  } else if (key == "gripper.grip_depth") {
    PACKTREE_RETURN_IF_ERROR(set_int(s.gripper.grip_depth, 0));
  } else if (key == "gripper.walls") {
    if (v != "0" && v != "1")
      return InvalidArgument("override 'gripper.walls': expected 0 or 1, found '" + v + "'");
    s.gripper.walls = v == "1";
  } else {
    return InvalidArgument("override: unknown key '" + key +
                           "' (known: scheme, stability, orientations, bin, items.kind, "
                           "items.side_min, items.side_max, items.side_step, items.height_step, "
                           "items.sequence_length, items.density, items.density_kind, "
                           "capacity.max_items, capacity.max_ems, capacity.max_candidates, "
                           "capacity.max_proposals, capacity.max_anchors, capacity.max_supporters, "
                           "capacity.max_support_edges, "
                           "reward.alpha, "
                           "reward.beta, fc_stride, fc_range, gripper.fingers, "
                           "gripper.finger_width, gripper.grip_depth, gripper.walls)");
  }
  return Status::Ok();  // cross-field checks: Setting::Validate once all overrides are applied
}

std::string RenamedPreset(const std::string& old_name) {
  if (old_name == "seed-e1") return "seed-c1";
  if (old_name == "seed-e2") return "seed-c2";
  return "";
}

StatusOr<Setting> ResolveSetting(const std::string& name,
                                 const std::vector<std::string>& overrides) {
  PACKTREE_ASSIGN_OR_RETURN(Setting s, NamedSetting(name));
  for (const auto& kv : overrides) PACKTREE_RETURN_IF_ERROR(ApplyOverride(s, kv));
  PACKTREE_RETURN_IF_ERROR(s.Validate());
  return s;
}

}  // namespace packtree
