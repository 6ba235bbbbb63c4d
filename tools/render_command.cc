// `packtree render`: pictures of packed episodes from a placements CSV.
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

namespace packtree::cli {

namespace {

struct RenderOptions {
  std::string placements, out, setting = "pct-s1";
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
  StatusOr<PlacementFile> file = ReadPlacementsCsv(o.placements);
  if (!file.ok()) return Fail(file.status());
  std::vector<cv::Mat> panels;
  for (int64_t seq : o.seqs) {
    const auto it = std::find(file->ids.begin(), file->ids.end(), seq);
    if (it == file->ids.end())
      return Fail(NotFound(o.placements + ": no sequence with seq = " + std::to_string(seq)));
    const std::vector<Box3>& boxes = file->placements[it - file->ids.begin()];
    for (size_t i = 0; i < boxes.size(); ++i)
      if (!InsideBin(boxes[i], setting->bin))
        return Fail(InvalidArgument(o.placements + ": seq " + std::to_string(seq) + " idx " +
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
  auto* cmd = app.add_subcommand("render", "Draw packed episodes of a placements CSV as a PNG");
  auto opt = std::make_shared<RenderOptions>();
  cmd->add_option("--placements", opt->placements, "Placements CSV (seq,idx,x,y,z,l,w,h)")
      ->required();
  cmd->add_option("--seq", opt->seqs, "Sequence id to draw (repeat for a sheet side by side)")
      ->required();
  cmd->add_option("--out", opt->out, "Output image (.png)")->required();
  cmd->add_option("--setting", opt->setting, "Named setting giving the bin")->default_val("pct-s1");
  cmd->add_option("--set", opt->overrides, "Setting override key=value (repeatable)");
  cmd->callback([opt, &run] { run = [opt] { return RunRender(*opt); }; });
}

}  // namespace packtree::cli
