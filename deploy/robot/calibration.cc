#include "deploy/robot/calibration.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/formats.h"

namespace packtree::deploy::robot {
namespace {

using nlohmann::json;

StatusOr<ContainerFrame> Degenerate(const std::string& why) {
  return InvalidArgument("container calibration: " + why);
}

// Every field of the cell config, in file order, with its JSON key: one table for the reader
// and the writer.
template <typename Config, typename F>
void ForEachCellField(Config& c, F&& f) {
  f("grid_unit_mm", c.grid_unit_mm);
  f("container_inner_mm", c.container_inner_mm);
  f("approach_mm", c.approach_mm);
  f("retreat_mm", c.retreat_mm);
  f("release_height_mm", c.release_height_mm);
  f("wall_clearance_mm", c.wall_clearance_mm);
  f("container_walls", c.container_walls);
  f("finger_check", c.finger_check);
  f("tcp_offset", c.tcp_offset);
  f("workspace_min_m", c.workspace_min_m);
  f("workspace_max_m", c.workspace_max_m);
  f("joint_motion", c.joint_motion);
  f("linear_motion", c.linear_motion);
  f("contact_motion", c.contact_motion);
  f("joint_limit", c.joint_limit);
  f("linear_limit", c.linear_limit);
  f("gripper_open", c.gripper_open);
  f("gripper_close", c.gripper_close);
  f("gripper_settle_s", c.gripper_settle_s);
  f("gripper_max_opening_mm", c.gripper_max_opening_mm);
  f("finger_width_mm", c.finger_width_mm);
  f("finger_thickness_mm", c.finger_thickness_mm);
  f("release_gap_mm", c.release_gap_mm);
  f("grasp_depth_mm", c.grasp_depth_mm);
  f("pick_approach_mm", c.pick_approach_mm);
  f("pick_retreat_mm", c.pick_retreat_mm);
}

json ToJson(double v) { return v; }
json ToJson(bool v) { return v; }
json ToJson(const std::string& v) { return v; }
json ToJson(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }
json ToJson(const UrPose& p) { return json::array({p.x, p.y, p.z, p.rx, p.ry, p.rz}); }
json ToJson(const SpeedAccel& s) { return json{{"speed", s.speed}, {"accel", s.accel}}; }

// Reads one field's value; `where` is "FILE: field 'KEY'" for the message.
Status FromJson(const json& j, const std::string& where, double& out) {
  if (!j.is_number()) return InvalidArgument(where + ": expected a number");
  out = j.get<double>();
  if (!std::isfinite(out)) return InvalidArgument(where + ": not a finite number");
  return Status::Ok();
}
Status FromJson(const json& j, const std::string& where, bool& out) {
  if (!j.is_boolean()) return InvalidArgument(where + ": expected true or false");
  out = j.get<bool>();
  return Status::Ok();
}

Status FromJson(const json& j, const std::string& where, std::string& out) {
  if (!j.is_string()) return InvalidArgument(where + ": expected a string");
  out = j.get<std::string>();
  return Status::Ok();
}
Status ReadArray(const json& j, const std::string& where, double* out, size_t n) {
  if (!j.is_array() || j.size() != n)
    return InvalidArgument(where + ": expected an array of " + std::to_string(n) + " numbers");
  for (size_t i = 0; i < n; ++i)
    PACKTREE_RETURN_IF_ERROR(FromJson(j[i], where + "[" + std::to_string(i) + "]", out[i]));
  return Status::Ok();
}
Status FromJson(const json& j, const std::string& where, Vec3& out) {
  return ReadArray(j, where, out.data(), 3);
}
Status FromJson(const json& j, const std::string& where, UrPose& out) {
  double v[6];
  PACKTREE_RETURN_IF_ERROR(ReadArray(j, where, v, 6));
  out = {v[0], v[1], v[2], v[3], v[4], v[5]};
  return Status::Ok();
}
Status FromJson(const json& j, const std::string& where, SpeedAccel& out) {
  if (!j.is_object() || j.size() != 2 || !j.contains("speed") || !j.contains("accel"))
    return InvalidArgument(where + ": expected {\"speed\": number, \"accel\": number}");
  PACKTREE_RETURN_IF_ERROR(FromJson(j["speed"], where + ".speed", out.speed));
  return FromJson(j["accel"], where + ".accel", out.accel);
}

StatusOr<json> ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open");
  std::stringstream text;
  text << in.rdbuf();
  json j = json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgument(path + ": not valid JSON");
  if (!j.is_object()) return InvalidArgument(path + ": expected a JSON object");
  return j;
}

// Every key of `j` is one of `keys` and every one of them is present.
Status CheckKeys(const json& j, const std::string& path, const std::set<std::string>& keys) {
  for (const auto& [key, value] : j.items())
    if (!keys.count(key)) return InvalidArgument(path + ": unknown field '" + key + "'");
  for (const auto& key : keys)
    if (!j.contains(key)) return InvalidArgument(path + ": missing field '" + key + "'");
  return Status::Ok();
}

std::string Where(const std::string& path, const std::string& key) {
  return path + ": field '" + key + "'";
}

Status Positive(double v, const char* key) {
  return v > 0 ? Status::Ok() : InvalidArgument(std::string("field '") + key + "' must be > 0");
}
Status NonNegative(double v, const char* key) {
  return v >= 0 ? Status::Ok() : InvalidArgument(std::string("field '") + key + "' must be >= 0");
}

}  // namespace

StatusOr<ContainerFrame> ContainerFrameFromPoints(const TaughtPoints& p, double min_separation_m) {
  // A refusal when `distance_m` (of `what`) is below the minimum.
  auto too_close = [min_separation_m](const std::string& what, double distance_m) {
    return Degenerate(what + " is " + std::to_string(distance_m * 1000) + " mm (need at least " +
                      std::to_string(min_separation_m * 1000) + " mm)");
  };
  const Vec3 along_x = Sub(p.x_point, p.origin);
  const double lx = Norm(along_x);
  if (lx < min_separation_m) return too_close("the x point's distance from the origin", lx);
  const Vec3 x = Scale(along_x, 1 / lx);
  const Vec3 toward_y = Sub(p.y_point, p.origin);
  const Vec3 normal = Cross(x, toward_y);  // |normal| = distance of the y point from the x line
  const double off_line = Norm(normal);
  if (off_line < min_separation_m)
    return too_close("the y point's distance from the x line (collinear points)", off_line);
  const Vec3 z = Scale(normal, 1 / off_line);
  if (z[2] <= 0)
    return Degenerate(
        "the floor normal points down: the y point must be on the +y side (counter-clockwise "
        "from +x seen from above)");
  const Vec3 y = Cross(z, x);
  ContainerFrame frame;
  for (int i = 0; i < 3; ++i) frame.base_from_container.r[i] = {x[i], y[i], z[i]};
  frame.base_from_container.t = p.origin;
  return frame;
}

StatusOr<TaughtPoints> ReadTaughtPoints(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(json j, ReadJsonFile(path));
  PACKTREE_RETURN_IF_ERROR(CheckKeys(j, path, {"origin", "x_point", "y_point"}));
  TaughtPoints p;
  PACKTREE_RETURN_IF_ERROR(FromJson(j["origin"], Where(path, "origin"), p.origin));
  PACKTREE_RETURN_IF_ERROR(FromJson(j["x_point"], Where(path, "x_point"), p.x_point));
  PACKTREE_RETURN_IF_ERROR(FromJson(j["y_point"], Where(path, "y_point"), p.y_point));
  return p;
}

StatusOr<ContainerFrame> ReadContainerFrame(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(json j, ReadJsonFile(path));
  PACKTREE_RETURN_IF_ERROR(CheckKeys(j, path, {"base_from_container"}));
  const std::string where = Where(path, "base_from_container");
  const json& m = j["base_from_container"];
  if (!m.is_array() || m.size() != 4) return InvalidArgument(where + ": expected 4 rows");
  double rows[4][4];
  for (int i = 0; i < 4; ++i)
    PACKTREE_RETURN_IF_ERROR(ReadArray(m[i], where + "[" + std::to_string(i) + "]", rows[i], 4));
  if (rows[3][0] != 0 || rows[3][1] != 0 || rows[3][2] != 0 || rows[3][3] != 1)
    return InvalidArgument(where + "[3]: the last row must be [0, 0, 0, 1]");
  ContainerFrame frame;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) frame.base_from_container.r[i][k] = rows[i][k];
    frame.base_from_container.t[i] = rows[i][3];
  }
  if (RotationError(frame.base_from_container.r) > 1e-6)
    return InvalidArgument(where + ": the 3x3 part is not a rotation (orthonormal, det 1)");
  return frame;
}

Status WriteContainerFrame(const std::string& path, const ContainerFrame& frame) {
  json m = json::array();
  for (int i = 0; i < 3; ++i) {
    const auto& r = frame.base_from_container.r[i];
    m.push_back({r[0], r[1], r[2], frame.base_from_container.t[i]});
  }
  m.push_back({0.0, 0.0, 0.0, 1.0});
  return WriteFileAtomically(path, json{{"base_from_container", m}}.dump(2) + "\n");
}

Status ValidateCellConfig(const CellConfig& c) {
  PACKTREE_RETURN_IF_ERROR(Positive(c.grid_unit_mm, "grid_unit_mm"));
  for (double v : c.container_inner_mm) PACKTREE_RETURN_IF_ERROR(Positive(v, "container_inner_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.approach_mm, "approach_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.retreat_mm, "retreat_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.release_height_mm, "release_height_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.wall_clearance_mm, "wall_clearance_mm"));
  for (int i = 0; i < 3; ++i)
    if (!(c.workspace_min_m[i] < c.workspace_max_m[i]))
      return InvalidArgument(
          "field 'workspace_min_m' must be below 'workspace_max_m' on every axis");
  const std::pair<const SpeedAccel*, const char*> motions[] = {
      {&c.joint_motion, "joint_motion"},
      {&c.linear_motion, "linear_motion"},
      {&c.contact_motion, "contact_motion"},
      {&c.joint_limit, "joint_limit"},
      {&c.linear_limit, "linear_limit"}};
  for (const auto& [m, key] : motions) {
    PACKTREE_RETURN_IF_ERROR(Positive(m->speed, key));
    PACKTREE_RETURN_IF_ERROR(Positive(m->accel, key));
  }
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.gripper_settle_s, "gripper_settle_s"));
  PACKTREE_RETURN_IF_ERROR(Positive(c.gripper_max_opening_mm, "gripper_max_opening_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.finger_width_mm, "finger_width_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.finger_thickness_mm, "finger_thickness_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.release_gap_mm, "release_gap_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.grasp_depth_mm, "grasp_depth_mm"));
  PACKTREE_RETURN_IF_ERROR(NonNegative(c.pick_approach_mm, "pick_approach_mm"));
  return NonNegative(c.pick_retreat_mm, "pick_retreat_mm");
}

StatusOr<CellConfig> ReadCellConfig(const std::string& path) {
  PACKTREE_ASSIGN_OR_RETURN(json j, ReadJsonFile(path));
  CellConfig config;
  std::set<std::string> keys;
  ForEachCellField(config, [&](const char* key, auto&) { keys.insert(key); });
  PACKTREE_RETURN_IF_ERROR(CheckKeys(j, path, keys));
  Status status;
  ForEachCellField(config, [&](const char* key, auto& field) {
    if (status.ok()) status = FromJson(j[key], Where(path, key), field);
  });
  PACKTREE_RETURN_IF_ERROR(status);
  const Status valid = ValidateCellConfig(config);
  if (!valid.ok()) return InvalidArgument(path + ": " + valid.message());
  return config;
}

Status WriteCellConfig(const std::string& path, const CellConfig& config) {
  json j = json::object();
  ForEachCellField(config, [&](const char* key, const auto& field) { j[key] = ToJson(field); });
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

}  // namespace packtree::deploy::robot
