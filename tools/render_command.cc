// `packtree render`: pictures of packed episodes from a placements CSV, or of the robot cell's
// containers from its JSON-lines log.
#include <algorithm>
#include <cstdio>
#include <memory>

#include "core/formats.h"
#include "tools/cli_common.h"
#include "tools/commands.h"
#ifdef PACKTREE_HAVE_OPENCV  // PACKTREE_WITH_OPENCV (tools/CMakeLists.txt)
#include <opencv2/imgcodecs.hpp>

#include "tools/render.h"
#endif
#ifdef PACKTREE_HAVE_DEPLOY_CELL
#include "deploy/cell/cell.h"
#endif

namespace packtree::cli {

namespace {

struct RenderOptions {
  std::string placements, cell_log, out, setting = "pct-s1";
  std::vector<int64_t> seqs;
  std::vector<std::string> overrides;
};

int RunRender(const RenderOptions& o) {
#ifndef PACKTREE_HAVE_OPENCV
  return Fail(FailedPrecondition(
      "render: " + o.out + " not written, this build has no OpenCV (PACKTREE_WITH_OPENCV=OFF)"));
#else
  StatusOr<Setting> setting = ResolveSetting(o.setting, o.overrides);
  if (!setting.ok()) return Fail(setting.status());
  if (o.placements.empty() == o.cell_log.empty())
    return Fail(InvalidArgument("render: give one of --placements and --cell-log"));
  StatusOr<PlacementFile> file = PlacementFile{};
  if (!o.cell_log.empty()) {
#ifdef PACKTREE_HAVE_DEPLOY_CELL
    // The cell's containers: its "placed" events, container k as seq k.
    StatusOr<std::vector<deploy::cell::CellEvent> > events = deploy::cell::ReadCellLog(o.cell_log);
    if (!events.ok()) return Fail(events.status());
    for (const deploy::cell::CellEvent& e : *events) {
      if (e.event != "placed") continue;
      while (static_cast<int>(file->ids.size()) <= e.container) {
        file->ids.push_back(static_cast<int64_t>(file->ids.size()));
        file->placements.emplace_back();
      }
      file->placements[e.container].push_back(e.placement);
    }
#else
    return Fail(FailedPrecondition("render --cell-log: this build has no deploy/cell"));
#endif
  } else {
    file = ReadPlacementsCsv(o.placements);
    if (!file.ok()) return Fail(file.status());
  }
  const std::string& source = o.placements.empty() ? o.cell_log : o.placements;
  std::vector<cv::Mat> panels;
  for (int64_t seq : o.seqs) {
    const auto it = std::find(file->ids.begin(), file->ids.end(), seq);
    if (it == file->ids.end())
      return Fail(NotFound(source + ": no sequence (container) with seq = " + std::to_string(seq)));
    const std::vector<Box3>& boxes = file->placements[it - file->ids.begin()];
    for (size_t i = 0; i < boxes.size(); ++i)
      if (!InsideBin(boxes[i], setting->bin))
        return Fail(InvalidArgument(source + ": seq " + std::to_string(seq) + " idx " +
                                    std::to_string(i) + " lies outside the bin of setting '" +
                                    setting->name + "' (pass --setting)"));
    panels.push_back(render::RenderEpisode(
        setting->bin, boxes,
        render::EpisodeCaption(seq, setting->bin, boxes) + " (" + setting->name + ")"));
  }
  const cv::Mat sheet = render::RenderSheet(panels);
  // Write next to the target and rename, so a failed write leaves nothing half-written.
  const std::string ext = o.out.size() > 4 ? o.out.substr(o.out.rfind('.')) : ".png";
  const std::string tmp = o.out + ".tmp" + ext;
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, sheet);
  } catch (const cv::Exception& e) {
    ok = false;
  }
  if (!ok || std::rename(tmp.c_str(), o.out.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Fail(IoError("cannot write image " + o.out));
  }
  std::fprintf(stderr, "wrote %s (%d x %d, %zu episode%s)\n", o.out.c_str(), sheet.cols, sheet.rows,
               panels.size(), panels.size() == 1 ? "" : "s");
  return 0;
#endif
}

}  // namespace

void AddRenderCommand(CLI::App& app, std::function<int()>& run) {
  auto* cmd = app.add_subcommand(
      "render", "Draw packed episodes of a placements CSV (or a cell log) as a PNG");
  auto opt = std::make_shared<RenderOptions>();
  cmd->add_option("--placements", opt->placements, "Placements CSV (seq,idx,x,y,z,l,w,h)");
  cmd->add_option("--cell-log", opt->cell_log,
                  "Or the robot cell's JSON-lines log (packtree cell --log): container k is seq k");
  cmd->add_option("--seq", opt->seqs, "Sequence id to draw (repeat for a sheet side by side)")
      ->required();
  cmd->add_option("--out", opt->out, "Output image (.png)")->required();
  cmd->add_option("--setting", opt->setting, "Named setting giving the bin")->default_val("pct-s1");
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->callback([opt, &run] { run = [opt] { return RunRender(*opt); }; });
}

}  // namespace packtree::cli
