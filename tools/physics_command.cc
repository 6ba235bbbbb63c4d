// `packtree physics`: do the packed stacks of a placements CSV stand under gravity (Bullet)?
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "core/formats.h"
#include "core/item_source.h"
#include "tools/cli_common.h"
#include "tools/commands.h"
// The options struct is plain C++ and always available; the functions need the library, built
// only with Bullet (PACKTREE_HAVE_PHYSICS, tools/CMakeLists.txt).
#include "physics/verifier.h"
#if defined(PACKTREE_HAVE_PHYSICS) && defined(PACKTREE_HAVE_OPENCV)
#include <opencv2/imgcodecs.hpp>

#include "tools/render.h"
#endif

namespace packtree::cli {

namespace {

struct PhysicsCommandOptions {
  std::string placements, setting, sequences, render;
  std::vector<std::string> overrides;
  std::vector<int64_t> render_seqs;
  uint64_t seed = 1;
  int64_t count = -1;
  bool json = false, summary_only = false;
  physics::PhysicsOptions physics;  // its defaults are the command's (docs/physics.md)
};

#ifdef PACKTREE_HAVE_PHYSICS
std::array<int32_t, 3> Sorted(int32_t a, int32_t b, int32_t c) {
  std::array<int32_t, 3> s{a, b, c};
  std::sort(s.begin(), s.end());
  return s;
}

// Each item's density, per sequence of `file`: from a sequence file (--sequences), regenerated
// from the setting and --seed when the setting draws densities (as `packtree eval` generated
// them), or the setting's constant. The items must match the placed sizes (any orientation).
StatusOr<std::vector<std::vector<float>>> Densities(const PhysicsCommandOptions& o,
                                                    const Setting& setting,
                                                    const PlacementFile& file, int64_t n,
                                                    std::string* source) {
  std::vector<std::vector<float>> out(n);
  SequenceFile seqs;
  std::map<int64_t, size_t> by_id;
  if (!o.sequences.empty()) {
    StatusOr<SequenceFile> f = ReadSequenceCsv(o.sequences);
    if (!f.ok()) return f.status();
    seqs = std::move(f).value();
    for (size_t k = 0; k < seqs.ids.size(); ++k) by_id[seqs.ids[k]] = k;
    *source = seqs.has_density ? "the density column of " + o.sequences
                               : o.sequences + " (no density column: density 1)";
  } else if (setting.items.density_kind == DensityKind::kUniform01) {
    *source = "the sequences of " + setting.name + " generated with seed " +
              std::to_string(o.seed) + " (as packtree eval without --sequences)";
  } else {
    for (int64_t k = 0; k < n; ++k) out[k].assign(file.placements[k].size(), setting.items.density);
    char value[32];
    std::snprintf(value, sizeof value, "%g", setting.items.density);
    *source = setting.name + "'s constant density " + value;
    return out;
  }
  for (int64_t k = 0; k < n; ++k) {
    const int64_t id = file.ids[k];
    ItemSequence generated;
    const ItemSequence* items = nullptr;
    if (!o.sequences.empty()) {
      auto it = by_id.find(id);
      if (it == by_id.end())
        return NotFound(o.sequences + ": no sequence with seq = " + std::to_string(id) + " (of " +
                        o.placements + ")");
      items = &seqs.sequences[it->second];
    } else {
      if (id < 0)
        return InvalidArgument(o.placements + ": seq " + std::to_string(id) +
                               " is not a generated sequence index; pass --sequences");
      StatusOr<ItemSequence> g = GenerateSequence(setting, o.seed, static_cast<uint64_t>(id));
      if (!g.ok()) return g.status();
      generated = std::move(g).value();
      items = &generated;
    }
    const std::vector<Box3>& boxes = file.placements[k];
    if (boxes.size() > items->size())
      return InvalidArgument(o.placements + ": seq " + std::to_string(id) + " places " +
                             std::to_string(boxes.size()) + " items, its sequence has " +
                             std::to_string(items->size()));
    for (size_t i = 0; i < boxes.size(); ++i) {
      const Size3& s = (*items)[i].size;
      if (Sorted(boxes[i].l, boxes[i].w, boxes[i].h) != Sorted(s.l, s.w, s.h))
        return InvalidArgument(o.placements + ": seq " + std::to_string(id) + " idx " +
                               std::to_string(i) + " is not the item of " +
                               (o.sequences.empty()
                                    ? "the sequence generated with --seed " + std::to_string(o.seed)
                                    : o.sequences) +
                               " (pass the --sequences or --seed the placements were made from)");
      out[k].push_back((*items)[i].density);
    }
  }
  return out;
}

nlohmann::json EpisodeJson(int64_t id, const physics::EpisodeOutcome& e, bool boxes) {
  nlohmann::json j = {{"seq", id},
                      {"items", e.boxes.size()},
                      {"stands", e.stands},
                      {"first_moved", e.first_moved},
                      {"moved_during", e.moved_during},
                      {"moved", e.moved_count},
                      {"blocked", e.blocked_count},
                      {"worst_displacement_m", e.worst_displacement_m},
                      {"worst_rotation_deg", e.worst_rotation_deg},
                      {"steps", e.steps}};
  if (boxes) {
    nlohmann::json arr = nlohmann::json::array();
    for (const physics::BoxOutcome& b : e.boxes)
      arr.push_back({{"settled_displacement_m", b.settled_displacement_m},
                     {"settled_rotation_deg", b.settled_rotation_deg},
                     {"final_displacement_m", b.final_displacement_m},
                     {"final_rotation_deg", b.final_rotation_deg},
                     {"settled", b.settled},
                     {"moved", b.moved},
                     {"blocked", b.blocked},
                     {"final_centre", {b.final_pose.cx, b.final_pose.cy, b.final_pose.cz}},
                     {"final_quaternion",
                      {b.final_pose.qx, b.final_pose.qy, b.final_pose.qz, b.final_pose.qw}}});
    j["boxes"] = std::move(arr);
  }
  return j;
}

// --render: for each --seq, the planned packing next to its settled state, one row per episode.
Status RenderSettled(const PhysicsCommandOptions& o, const Setting& setting,
                     const PlacementFile& file,
                     const std::vector<physics::EpisodeOutcome>& results) {
#ifndef PACKTREE_HAVE_OPENCV
  return FailedPrecondition("physics: " + o.render +
                            " not written, this build has no OpenCV (PACKTREE_WITH_OPENCV=OFF)");
#else
  std::vector<cv::Mat> rows;
  for (int64_t seq : o.render_seqs) {
    const auto it = std::find(file.ids.begin(), file.ids.begin() + results.size(), seq);
    if (it == file.ids.begin() + results.size())
      return NotFound(o.placements + ": no verified sequence with seq = " + std::to_string(seq));
    const size_t k = it - file.ids.begin();
    const std::vector<Box3>& boxes = file.placements[k];
    const physics::EpisodeOutcome& r = results[k];
    std::vector<render::PosedBox> posed;
    for (size_t i = 0; i < boxes.size(); ++i) {
      const physics::BoxPose& p = r.boxes[i].final_pose;
      posed.push_back(
          {p.cx, p.cy, p.cz, p.qx, p.qy, p.qz, p.qw, boxes[i].size(), r.boxes[i].moved});
    }
    char caption[160];
    std::snprintf(caption, sizeof caption, "seq %lld settled: %s, first moved %d (at %d)",
                  static_cast<long long>(seq), r.stands ? "stands" : "falls", r.first_moved,
                  r.moved_during);
    rows.push_back(render::RenderSheet(
        {render::RenderEpisode(setting.bin, boxes,
                               render::EpisodeCaption(seq, setting.bin, boxes) + " planned"),
         render::RenderPosed(setting.bin, posed, caption)}));
  }
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  const std::string ext = o.render.size() > 4 ? o.render.substr(o.render.rfind('.')) : ".png";
  const std::string tmp = o.render + ".tmp" + ext;
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, sheet);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || std::rename(tmp.c_str(), o.render.c_str()) != 0) {
    std::remove(tmp.c_str());
    return IoError("cannot write image " + o.render);
  }
  std::fprintf(stderr, "wrote %s (%zu episode%s, planned | settled)\n", o.render.c_str(),
               rows.size(), rows.size() == 1 ? "" : "s");
  return Status::Ok();
#endif
}
#endif

int RunPhysics(const PhysicsCommandOptions& o) {
#ifndef PACKTREE_HAVE_PHYSICS
  return Fail(FailedPrecondition(
      "physics: this build has no physics verifier (Bullet was not found: install "
      "libbullet-dev and configure with -DPACKTREE_BUILD_PHYSICS=ON)"));
#else
  StatusOr<Setting> setting = ResolveSetting(o.setting, o.overrides);
  if (!setting.ok()) return Fail(setting.status());
  const physics::PhysicsOptions& po = o.physics;
  if (Status st = physics::ValidateOptions(po); !st.ok()) return Fail(st);

  StatusOr<PlacementFile> file = ReadPlacementsCsv(o.placements);
  if (!file.ok()) return Fail(file.status());
  const int64_t total = static_cast<int64_t>(file->ids.size());
  const int64_t n = o.count < 0 ? total : std::min(o.count, total);
  for (int64_t k = 0; k < n; ++k) {
    const std::vector<Box3>& boxes = file->placements[k];
    for (size_t i = 0; i < boxes.size(); ++i)
      if (!InsideBin(boxes[i], setting->bin))
        return Fail(InvalidArgument(
            o.placements + ": seq " + std::to_string(file->ids[k]) + " idx " + std::to_string(i) +
            " lies outside the bin of setting '" + setting->name + "' (pass --setting)"));
  }
  std::string density_source;
  StatusOr<std::vector<std::vector<float>>> densities =
      Densities(o, *setting, *file, n, &density_source);
  if (!densities.ok()) return Fail(densities.status());

  std::vector<physics::EpisodeOutcome> results(n);
  Progress progress("physics " + setting->name, n);
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t k = 0; k < n; ++k) {
    StatusOr<physics::EpisodeOutcome> r =
        physics::SimulateEpisode(setting->bin, file->placements[k], (*densities)[k], po);
    if (!r.ok())
      return Fail(Status(r.status().code(), o.placements + ": seq " + std::to_string(file->ids[k]) +
                                                ": " + r.status().message()));
    results[k] = std::move(r).value();
    progress.Update(k + 1);
  }
  progress.Finish();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!o.render.empty()) {
    if (o.render_seqs.empty()) return Fail(InvalidArgument("--render needs at least one --seq"));
    if (Status st = RenderSettled(o, *setting, *file, results); !st.ok()) return Fail(st);
  }

  int64_t standing = 0, boxes = 0, moved = 0, blocked = 0;
  double worst = 0, worst_rot = 0;
  for (const auto& r : results) {
    standing += r.stands;
    boxes += static_cast<int64_t>(r.boxes.size());
    moved += r.moved_count;
    blocked += r.blocked_count;
    worst = std::max(worst, r.worst_displacement_m);
    worst_rot = std::max(worst_rot, r.worst_rotation_deg);
  }
  const double stand_share = n > 0 ? static_cast<double>(standing) / n : 0.0;
  const double moved_share = boxes > 0 ? static_cast<double>(moved) / boxes : 0.0;
  if (o.json) {
    nlohmann::json episodes = nlohmann::json::array();
    if (!o.summary_only)
      for (int64_t k = 0; k < n; ++k)
        episodes.push_back(EpisodeJson(file->ids[k], results[k], true));
    nlohmann::json j = {{"placements", o.placements},
                        {"setting", setting->name},
                        {"stability", ToString(setting->stability)},
                        {"densities", density_source},
                        {"options",
                         {{"container_m", po.container_m},
                          {"friction", po.friction},
                          {"restitution", po.restitution},
                          {"release_height_m", po.release_height_m},
                          {"lateral_clearance_m", po.lateral_clearance_m},
                          {"time_step_s", po.time_step_s},
                          {"solver_iterations", po.solver_iterations},
                          {"tolerance_m", po.tolerance_m},
                          {"tolerance_deg", po.tolerance_deg},
                          {"mass_density_kg_m3", po.mass_density_kg_m3},
                          {"min_density", po.min_density}}},
                        {"summary",
                         {{"episodes", n},
                          {"standing", standing},
                          {"standing_share", stand_share},
                          {"boxes", boxes},
                          {"moved_boxes", moved},
                          {"moved_share", moved_share},
                          {"blocked_releases", blocked},
                          {"worst_displacement_m", worst},
                          {"worst_rotation_deg", worst_rot},
                          {"wall_seconds", wall}}},
                        {"episodes", std::move(episodes)}};
    std::printf("%s\n", j.dump().c_str());
    return 0;
  }
  if (!o.summary_only) {
    std::printf("%8s %6s %6s %11s %12s %6s %10s %9s\n", "seq", "items", "stands", "first_moved",
                "moved_during", "moved", "worst_m", "worst_deg");
    for (int64_t k = 0; k < n; ++k) {
      const physics::EpisodeOutcome& r = results[k];
      std::printf("%8lld %6zu %6s %11d %12d %6d %10.4f %9.2f\n",
                  static_cast<long long>(file->ids[k]), r.boxes.size(), r.stands ? "yes" : "no",
                  r.first_moved, r.moved_during, r.moved_count, r.worst_displacement_m,
                  r.worst_rotation_deg);
    }
  }
  std::printf(
      "%s: %lld episodes, %.2f%% stand (%lld); %lld boxes, %.2f%% moved (%lld); worst "
      "displacement %.4f m, worst rotation %.2f deg\n",
      setting->name.c_str(), static_cast<long long>(n), 100.0 * stand_share,
      static_cast<long long>(standing), static_cast<long long>(boxes), 100.0 * moved_share,
      static_cast<long long>(moved), worst, worst_rot);
  std::printf(
      "(stability %s; friction %g, release %g m, container %g m, time step %g s, %d "
      "solver iterations, tolerance %g m / %g deg; densities: %s; %.2f s wall)\n",
      ToString(setting->stability), po.friction, po.release_height_m, po.container_m,
      po.time_step_s, po.solver_iterations, po.tolerance_m, po.tolerance_deg,
      density_source.c_str(), wall);
  return 0;
#endif
}

}  // namespace

void AddPhysicsCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand(
      "physics",
      "Check in a Bullet simulation whether the packed stacks of a placements CSV stand");
  auto opt = std::make_shared<PhysicsCommandOptions>();
  cmd->add_option("placements", opt->placements, "Placements CSV (seq,idx,x,y,z,l,w,h)")
      ->required();
  cmd->add_option("--setting", opt->setting, "Named setting the placements were packed in")
      ->required();
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->add_option("--sequences", opt->sequences,
                  "Sequence CSV the placements were packed from (its density column gives the "
                  "masses; default: the setting's densities)");
  cmd->add_option("--seed", opt->seed,
                  "Seed of the generated sequences (settings that draw densities, e.g. pct-s3)")
      ->default_val(1);
  cmd->add_option("--count", opt->count, "Verify only the first COUNT episodes (default: all)")
      ->default_val(-1);
  cmd->add_option("--friction", opt->physics.friction, "Coulomb friction of every contact")
      ->capture_default_str();
  cmd->add_option("--restitution", opt->physics.restitution, "Restitution of every contact")
      ->capture_default_str();
  cmd->add_option("--release-height", opt->physics.release_height_m,
                  "Height above its planned place each box is released from (m)")
      ->capture_default_str();
  cmd->add_option("--container", opt->physics.container_m,
                  "Real length of the bin's longest side (m)")
      ->capture_default_str();
  cmd->add_option("--clearance", opt->physics.lateral_clearance_m,
                  "Each box is simulated this much narrower in length and width (m)")
      ->capture_default_str();
  cmd->add_option("--time-step", opt->physics.time_step_s, "Fixed simulation time step (s)")
      ->capture_default_str();
  cmd->add_option("--solver-iterations", opt->physics.solver_iterations,
                  "Constraint solver iterations")
      ->capture_default_str();
  cmd->add_option("--tolerance", opt->physics.tolerance_m,
                  "A box moved when its centre left its plan by more than this (m)")
      ->capture_default_str();
  cmd->add_option("--tolerance-deg", opt->physics.tolerance_deg,
                  "... or it turned more than this (deg)")
      ->capture_default_str();
  cmd->add_option("--mass-density", opt->physics.mass_density_kg_m3,
                  "Mass per cubic metre of an item of density 1 (kg/m^3)")
      ->capture_default_str();
  cmd->add_option("--render", opt->render,
                  "Draw the planned and the settled packing of each --seq into this PNG");
  cmd->add_option("--seq", opt->render_seqs, "Sequence id to draw with --render (repeatable)");
  cmd->add_option("--min-density", opt->physics.min_density,
                  "Item densities below this are simulated as this (Bullet cannot hold stacks "
                  "with mass ratios of several hundred)")
      ->capture_default_str();
  cmd->add_flag("--json", opt->json, "Print one JSON object (every episode and box) instead");
  cmd->add_flag("--summary-only", opt->summary_only, "Print only the summary (no episode rows)");
  cmd->callback([opt, &run] { run = [opt] { return RunPhysics(*opt); }; });
}

}  // namespace packtree::cli
