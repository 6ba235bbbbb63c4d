#include "deploy/vision/accuracy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/random.h"

namespace packtree::deploy::vision {

const char* SceneKindName(SceneKind kind) {
  switch (kind) {
    case SceneKind::kSingle:
      return "single";
    case SceneKind::kTouching:
      return "touching";
    case SceneKind::kStacked:
      return "stacked";
    case SceneKind::kClutter:
      return "clutter";
    case SceneKind::kOffGrid:
      return "off-grid";
  }
  return "?";
}

namespace {

double Uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.NextDouble(); }

// A side of k grid units, k uniform in [lo, hi] (metres).
double GridSide(Rng& rng, const MeasureOptions& o, int lo, int hi) {
  return static_cast<double>(rng.Uniform(lo, hi)) * o.grid_mm * 1e-3;
}

// Footprint circles apart (with a 5 mm gap), so clutter boxes never overlap.
bool FarFromAll(const std::vector<SyntheticBox>& boxes, const SyntheticBox& b) {
  for (const SyntheticBox& o : boxes) {
    const double need = 0.5 * std::hypot(o.l, o.w) + 0.5 * std::hypot(b.l, b.w) + 0.005;
    if (std::hypot(o.x - b.x, o.y - b.y) < need) return false;
  }
  return true;
}

// Puts `box`'s centre at (along, lateral) in `ref`'s own frame (its x axis at ref.yaw_deg).
void PlaceAtOffset(const SyntheticBox& ref, double along, double lateral, SyntheticBox* box) {
  const double c = std::cos(ref.yaw_deg * M_PI / 180), s = std::sin(ref.yaw_deg * M_PI / 180);
  box->x = ref.x + along * c - lateral * s;
  box->y = ref.y + along * s + lateral * c;
}

}  // namespace

RandomScene MakeRandomScene(SceneKind kind, const Intrinsics& in, const MeasureOptions& o,
                            uint64_t seed, uint64_t index) {
  Rng rng(seed, index);
  RandomScene out;
  out.kind = kind;
  out.noise.seed = seed;
  out.noise.stream = index + (uint64_t{1} << 32);
  const double tool_height = Uniform(rng, 0.50, 0.60);
  out.capture.base_from_tool =
      DownwardToolPose({0.45 + Uniform(rng, -0.05, 0.05), Uniform(rng, -0.05, 0.05), tool_height},
                       Uniform(rng, -45, 45), Uniform(rng, -5, 5));
  out.capture.tool_from_camera = ExampleToolFromCamera();
  const double tilt_axis = Uniform(rng, 0, 360) * M_PI / 180;
  out.scene.base_from_plane =
      Transform::FromAxisAngle({std::cos(tilt_axis), std::sin(tilt_axis), 0}, Uniform(rng, 0, 5),
                               {0.45, 0.05, Uniform(rng, -0.01, 0.01)});
  // Where the optical axis meets the table: the scene's centre.
  const Transform plane_from_camera =
      out.scene.base_from_plane.Inverse() * out.capture.BaseFromCamera();
  const Vec3 eye = plane_from_camera.Apply({0, 0, 0}),
             axis = plane_from_camera.ApplyLinear({0, 0, 1});
  const double cx = eye.x - eye.z / axis.z * axis.x, cy = eye.y - eye.z / axis.z * axis.y;
  const int lo = o.min_units, hi = o.max_units;
  auto random_box = [&](double range_m) {
    SyntheticBox b;
    b.l = GridSide(rng, o, lo, hi);
    b.w = GridSide(rng, o, lo, hi);
    b.h = GridSide(rng, o, lo, hi);
    b.x = cx + Uniform(rng, -range_m, range_m);
    b.y = cy + Uniform(rng, -range_m, range_m);
    b.yaw_deg = Uniform(rng, 0, 180);
    return b;
  };
  std::vector<SyntheticBox>& boxes = out.scene.boxes;
  switch (kind) {
    case SceneKind::kSingle:
      boxes.push_back(random_box(0.06));
      break;
    case SceneKind::kOffGrid: {
      SyntheticBox b = random_box(0.06);
      // One side (l, w or h) 8..12 mm off the grid, kept within the side range.
      double* side = rng.Below(3) == 0 ? &b.l : rng.Below(2) == 0 ? &b.w : &b.h;
      const double off = Uniform(rng, 0.008, 0.012);
      *side = *side + off > hi * o.grid_mm * 1e-3 ? *side - off : *side + off;
      boxes.push_back(b);
      break;
    }
    case SceneKind::kTouching: {
      SyntheticBox a = random_box(0.04), b = random_box(0);
      while (b.h == a.h) b.h = GridSide(rng, o, lo, hi);
      b.yaw_deg = a.yaw_deg;
      const double along = 0.5 * (a.l + b.l),
                   lateral = Uniform(rng, -0.5, 0.5) * std::abs(a.w - b.w);
      PlaceAtOffset(a, along, lateral, &b);
      boxes.push_back(a);
      boxes.push_back(b);
      break;
    }
    case SceneKind::kStacked: {
      SyntheticBox lower = random_box(0.04);
      lower.l = GridSide(rng, o, std::min(lo + 1, hi), hi);
      lower.w = GridSide(rng, o, std::min(lo + 1, hi), hi);
      SyntheticBox upper = lower;
      const double unit = o.grid_mm * 1e-3;
      upper.l = GridSide(rng, o, lo, static_cast<int>(std::lround(lower.l / unit)) - 1);
      upper.w = GridSide(rng, o, lo, static_cast<int>(std::lround(lower.w / unit)) - 1);
      upper.h = GridSide(rng, o, lo, hi);
      upper.bottom = lower.h;
      const double mx = 0.5 * (lower.l - upper.l) - 0.010, my = 0.5 * (lower.w - upper.w) - 0.010;
      const double dx = Uniform(rng, -mx, mx), dy = Uniform(rng, -my, my);
      PlaceAtOffset(lower, dx, dy, &upper);
      boxes.push_back(lower);
      boxes.push_back(upper);
      break;
    }
    case SceneKind::kClutter: {
      const int n = static_cast<int>(rng.Uniform(3, 5));
      for (int k = 0, tries = 0; k < n && tries < 200; ++tries) {
        SyntheticBox b = random_box(0.15);
        if (!FarFromAll(boxes, b)) continue;
        boxes.push_back(b);
        ++k;
      }
      if (rng.NextDouble() < 0.3) {  // one more, centred on the image's right border
        SyntheticBox b = random_box(0);
        const Vec3 d = plane_from_camera.ApplyLinear(
            Deproject(in, in.width - 1, Uniform(rng, 0.3, 0.7) * in.height, 1.0));
        const double t = -eye.z / d.z;
        b.x = eye.x + t * d.x;
        b.y = eye.y + t * d.y;
        if (FarFromAll(boxes, b)) boxes.push_back(b);
      }
      break;
    }
  }
  return out;
}

SceneOutcome EvaluateScene(const RandomScene& scene, const Intrinsics& in,
                           const MeasureOptions& options) {
  SceneOutcome out;
  out.kind = scene.kind;
  const DepthImage image =
      RenderDepth(in, scene.capture.BaseFromCamera(), scene.scene, scene.noise);
  const auto start = std::chrono::steady_clock::now();
  const StatusOr<MeasuredBox> m = MeasureNextBox(image, scene.capture, options);
  out.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!m.ok()) {
    out.result = SceneOutcome::kNone;
    out.note = m.status().message();
    return out;
  }
  // The truth: the highest box whose top face holds the grasp point.
  const Vec3 p = scene.scene.base_from_plane.Inverse().Apply(m->grasp_position_base);
  const SyntheticBox* truth = nullptr;
  for (const SyntheticBox& b : scene.scene.boxes) {
    const double c = std::cos(b.yaw_deg * M_PI / 180), s = std::sin(b.yaw_deg * M_PI / 180);
    const double lx = (p.x - b.x) * c + (p.y - b.y) * s, ly = -(p.x - b.x) * s + (p.y - b.y) * c;
    if (std::abs(lx) > 0.5 * b.l + 0.003 || std::abs(ly) > 0.5 * b.w + 0.003) continue;
    if (std::abs(p.z - (b.bottom + b.h)) > 0.008) continue;
    if (!truth || b.bottom + b.h > truth->bottom + truth->h) truth = &b;
  }
  if (!truth) {
    out.result = SceneOutcome::kWrong;
    out.note = "the grasp point is on no box's top face";
    return out;
  }
  out.matched = true;
  const double g = options.grid_mm;
  const double tl = std::max(truth->l, truth->w) * 1e3, tw = std::min(truth->l, truth->w) * 1e3,
               th = truth->h * 1e3;
  out.error_l_mm = m->length_mm - tl;
  out.error_w_mm = m->width_mm - tw;
  out.error_h_mm = m->height_mm - th;
  auto on_grid = [g](double v) { return std::abs(v / g - std::round(v / g)) < 1e-6; };
  const bool grid_box = on_grid(tl) && on_grid(tw) && on_grid(th);
  if (!m->measurable) {
    out.result = grid_box ? SceneOutcome::kUnmeasurable : SceneOutcome::kRight;
    out.note = m->reason;
  } else {
    const bool same = grid_box && m->length_units == std::lround(tl / g) &&
                      m->width_units == std::lround(tw / g) &&
                      m->height_units == std::lround(th / g);
    out.result = same ? SceneOutcome::kRight : SceneOutcome::kWrong;
    if (!same) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "snapped %dx%dx%d units, truth %.0fx%.0fx%.0f mm",
                    m->length_units, m->width_units, m->height_units, tl, tw, th);
      out.note = buf;
    }
  }
  return out;
}

namespace {

void Stats(std::vector<double> v, double* median, double* p95, double* max) {
  if (v.empty()) return;
  std::sort(v.begin(), v.end());
  *median = v[v.size() / 2];
  *p95 = v[static_cast<size_t>(std::ceil(0.95 * v.size())) - 1];
  *max = v.back();
}

AccuracyRow Row(const std::string& kind, const std::vector<const SceneOutcome*>& outcomes) {
  AccuracyRow row;
  row.kind = kind;
  row.scenes = static_cast<int>(outcomes.size());
  std::vector<double> l, w, h, sl, sw, sh;
  double ms = 0;
  for (const SceneOutcome* o : outcomes) {
    ms += o->ms;
    row.right += o->result == SceneOutcome::kRight;
    row.wrong += o->result == SceneOutcome::kWrong;
    row.unmeasurable += o->result == SceneOutcome::kUnmeasurable;
    row.none += o->result == SceneOutcome::kNone;
    if (!o->matched) continue;
    ++row.matched;
    l.push_back(std::abs(o->error_l_mm));
    w.push_back(std::abs(o->error_w_mm));
    h.push_back(std::abs(o->error_h_mm));
    sl.push_back(o->error_l_mm);
    sw.push_back(o->error_w_mm);
    sh.push_back(o->error_h_mm);
  }
  Stats(l, &row.l_median, &row.l_p95, &row.l_max);
  Stats(w, &row.w_median, &row.w_p95, &row.w_max);
  Stats(h, &row.h_median, &row.h_p95, &row.h_max);
  double unused0 = 0, unused1 = 0;
  Stats(sl, &row.bias_l, &unused0, &unused1);
  Stats(sw, &row.bias_w, &unused0, &unused1);
  Stats(sh, &row.bias_h, &unused0, &unused1);
  const double n = std::max(1, row.scenes);
  row.right /= n;
  row.wrong /= n;
  row.unmeasurable /= n;
  row.none /= n;
  row.ms_mean = ms / n;
  return row;
}

}  // namespace

std::vector<AccuracyRow> SummarizeAccuracy(const std::vector<SceneOutcome>& outcomes) {
  std::vector<AccuracyRow> rows;
  std::vector<const SceneOutcome*> all;
  for (int k = 0; k < kSceneKinds; ++k) {
    std::vector<const SceneOutcome*> of_kind;
    for (const SceneOutcome& o : outcomes)
      if (static_cast<int>(o.kind) == k) of_kind.push_back(&o);
    if (!of_kind.empty()) rows.push_back(Row(SceneKindName(static_cast<SceneKind>(k)), of_kind));
  }
  for (const SceneOutcome& o : outcomes) all.push_back(&o);
  rows.push_back(Row("all", all));
  return rows;
}

std::string AccuracyMarkdown(const std::vector<AccuracyRow>& rows) {
  std::string out =
      "| kind | scenes | l error mm (median / p95 / max) | w error mm | h error mm | right | "
      "unmeasurable | wrong | no box | ms |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const AccuracyRow& r : rows) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "| %s | %d | %.2f / %.2f / %.2f | %.2f / %.2f / %.2f | %.2f / %.2f / %.2f | "
                  "%.1f%% | %.1f%% | %.1f%% | %.1f%% | %.0f |\n",
                  r.kind.c_str(), r.scenes, r.l_median, r.l_p95, r.l_max, r.w_median, r.w_p95,
                  r.w_max, r.h_median, r.h_p95, r.h_max, 100 * r.right, 100 * r.unmeasurable,
                  100 * r.wrong, 100 * r.none, r.ms_mean);
    out += buf;
  }
  return out;
}

}  // namespace packtree::deploy::vision
