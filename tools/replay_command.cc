// `packtree replay inspect|verify|render`: deterministic inspection of replay files
// (docs/replay_format.md). Output depends only on the file's content.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/cli_common.h"
#include "tools/commands.h"
#include "train/replay_io.h"

#ifdef PACKTREE_HAVE_OPENCV  // PACKTREE_WITH_OPENCV (tools/CMakeLists.txt)
#include <opencv2/imgcodecs.hpp>

#include "tools/render.h"
#define PACKTREE_REPLAY_RENDER 1
#endif

namespace packtree::cli {
namespace {

struct ReplayOptions {
  std::string file, out;
  // inspect / verify: the set (several files, or a folder: its replay*.h5, e.g. the
  // replay_rank<R>.h5 of a data-parallel run, docs/cluster.md); `file` is each in turn.
  std::vector<std::string> files;
  int64_t episode = -1;
  int64_t step = -1;  // render: the decision at this step, with its leaves
  bool json = false;
};

// Mean, min, quartiles (linear interpolation between order statistics at p (n - 1)) and max.
struct Distribution {
  int64_t count = 0;
  double mean = 0, min = 0, q1 = 0, median = 0, q3 = 0, max = 0;
};

Distribution Describe(std::vector<double> v) {
  Distribution d;
  d.count = static_cast<int64_t>(v.size());
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;  // ascending order: the same sum on every run
  d.mean = sum / static_cast<double>(v.size());
  auto quantile = [&](double p) {
    const double pos = p * static_cast<double>(v.size() - 1);
    const size_t lo = static_cast<size_t>(pos);
    const size_t hi = std::min(lo + 1, v.size() - 1);
    return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
  };
  d.min = v.front();
  d.q1 = quantile(0.25);
  d.median = quantile(0.5);
  d.q3 = quantile(0.75);
  d.max = v.back();
  return d;
}

nlohmann::json ToJson(const Distribution& d) {
  return {{"count", d.count},   {"mean", d.mean}, {"min", d.min}, {"q1", d.q1},
          {"median", d.median}, {"q3", d.q3},     {"max", d.max}};
}

void PrintDistribution(const char* label, const Distribution& d, const char* format) {
  std::printf("%-16s", label);
  const std::pair<const char*, double> parts[] = {{"mean", d.mean}, {"min", d.min},
                                                  {"q1", d.q1},     {"median", d.median},
                                                  {"q3", d.q3},     {"max", d.max}};
  for (const auto& [name, value] : parts) {
    std::printf(" %s ", name);
    std::printf(format, value);
  }
  std::printf("\n");
}

std::string BoxText(const Box3& b) {
  char s[80];
  std::snprintf(s, sizeof s, "%d,%d,%d,%d,%d,%d", b.x, b.y, b.z, b.l, b.w, b.h);
  return s;
}

nlohmann::json BoxJson(const Box3& b) { return {b.x, b.y, b.z, b.l, b.w, b.h}; }

// Transitions of `episode` in step order.
std::vector<int64_t> EpisodeTransitions(const train::ReplayData& d, int64_t episode) {
  std::vector<int64_t> ts;
  for (int64_t t = 0; t < d.size(); ++t)
    if (d.episode_id[t] == episode) ts.push_back(t);
  std::stable_sort(ts.begin(), ts.end(),
                   [&](int64_t a, int64_t b) { return d.step[a] < d.step[b]; });
  return ts;
}

const train::EpisodeRecord* FindRecord(const train::ReplayData& d, int64_t episode) {
  for (const auto& r : d.episodes)
    if (r.episode_id == episode) return &r;
  return nullptr;
}

int InspectEpisode(const ReplayOptions& o, const train::ReplayData& d) {
  const std::vector<int64_t> ts = EpisodeTransitions(d, o.episode);
  const train::EpisodeRecord* record = FindRecord(d, o.episode);
  if (ts.empty() && !record)
    return Fail(NotFound("replay " + o.file + ": no episode " + std::to_string(o.episode)));
  if (o.json) {
    nlohmann::json j;
    j["episode"] = o.episode;
    j["record"] = nullptr;
    if (record)
      j["record"] = {{"seed", record->seed},
                     {"utilization", record->utilization},
                     {"num_packed", record->num_packed},
                     {"return", record->episode_return}};
    j["transitions"] = nlohmann::json::array();
    for (int64_t t : ts)
      j["transitions"].push_back({{"index", t},
                                  {"step", d.step[t]},
                                  {"item", {d.item[t].size.l, d.item[t].size.w, d.item[t].size.h}},
                                  {"density", d.item[t].density},
                                  {"boxes", d.num_boxes[t]},
                                  {"candidates", d.num_candidates[t]},
                                  {"action", d.action[t]},
                                  {"heuristic_action", d.heuristic_action[t]},
                                  {"placement", BoxJson(d.placement[t])},
                                  {"reward", d.reward[t]},
                                  {"done", d.done[t] != 0},
                                  {"value", d.value[t]},
                                  {"log_prob", d.log_prob[t]}});
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("episode %lld of %s\n", static_cast<long long>(o.episode), o.file.c_str());
  if (record)
    std::printf("  finished: %d items packed, utilization %.4f, return %.4f, seed %llu\n",
                record->num_packed, record->utilization, record->episode_return,
                static_cast<unsigned long long>(record->seed));
  else
    std::printf("  still running when the file was written (no episode record)\n");
  std::printf("%5s %9s %5s %5s %6s %6s %-22s %8s %4s %8s %9s\n", "step", "item", "boxes", "cands",
              "action", "heur", "placement x,y,z,l,w,h", "reward", "done", "value", "log_prob");
  for (int64_t t : ts) {
    char item[40];
    std::snprintf(item, sizeof item, "%dx%dx%d", d.item[t].size.l, d.item[t].size.w,
                  d.item[t].size.h);
    std::printf("%5d %9s %5d %5d %6d %6d %-22s %8.4f %4d %8.4f %9.4f\n", d.step[t], item,
                d.num_boxes[t], d.num_candidates[t], d.action[t], d.heuristic_action[t],
                BoxText(d.placement[t]).c_str(), d.reward[t], d.done[t], d.value[t], d.log_prob[t]);
  }
  return 0;
}

// json_out (non-null): the --json object goes there instead of stdout.
int Inspect(const ReplayOptions& o, nlohmann::json* json_out = nullptr) {
  StatusOr<train::ReplayData> data = train::ReadReplay(o.file);
  if (!data.ok()) return Fail(data.status());
  const train::ReplayData& d = *data;
  if (o.episode >= 0) return InspectEpisode(o, d);

  std::vector<double> util, packed, ret;
  for (const auto& r : d.episodes) {
    util.push_back(r.utilization);
    packed.push_back(r.num_packed);
    ret.push_back(r.episode_return);
  }
  std::map<int64_t, bool> running;  // episodes with transitions but no record
  for (int64_t t = 0; t < d.size(); ++t) running[d.episode_id[t]] = true;
  for (const auto& r : d.episodes) running.erase(r.episode_id);
  const Distribution du = Describe(util), dp = Describe(packed), dr = Describe(ret);

  nlohmann::json config = nlohmann::json::parse(d.config_json, nullptr, false);
  const int64_t proposer_rows = std::count(d.cand_source.begin(), d.cand_source.end(),
                                           static_cast<uint8_t>(CandidateSource::kProposer));
  if (o.json) {
    nlohmann::json j;
    j["file"] = o.file;
    j["schema_version"] = d.schema_version;
    j["commits"] = d.commits;
    j["bin"] = {d.bin.l, d.bin.w, d.bin.h};
    j["transitions"] = d.size();
    j["box_rows"] = d.box_x.size();
    j["candidate_rows"] = d.cand_x.size();
    j["proposer_candidate_rows"] = proposer_rows;
    j["episodes"] = {{"finished", d.episodes.size()}, {"running", running.size()}};
    j["utilization"] = ToJson(du);
    j["num_packed"] = ToJson(dp);
    j["return"] = ToJson(dr);
    j["config"] = config.is_discarded() ? nlohmann::json(d.config_json) : config;
    if (json_out != nullptr)
      *json_out = std::move(j);
    else
      std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("replay %s\n", o.file.c_str());
  std::printf("%-16s %d\n", "schema version", d.schema_version);
  std::printf("%-16s %lld\n", "commits", static_cast<long long>(d.commits));
  std::printf("%-16s %dx%dx%d\n", "bin", d.bin.l, d.bin.w, d.bin.h);
  if (!config.is_discarded() && config.is_object() && config.contains("setting")) {
    std::string overrides;
    if (config.contains("overrides") && config["overrides"].is_array())
      for (const auto& x : config["overrides"])
        overrides +=
            (overrides.empty() ? "" : " ") + (x.is_string() ? x.get<std::string>() : x.dump());
    const nlohmann::json& name = config["setting"];
    std::printf("%-16s %s%s%s\n", "setting",
                name.is_string() ? name.get<std::string>().c_str() : name.dump().c_str(),
                overrides.empty() ? "" : " with ", overrides.c_str());
  }
  std::printf("%-16s %lld (%zu box rows, %zu candidate rows, %lld of them from a proposer)\n",
              "transitions", static_cast<long long>(d.size()), d.box_x.size(), d.cand_x.size(),
              static_cast<long long>(proposer_rows));
  std::printf("%-16s %zu finished, %zu still running\n", "episodes", d.episodes.size(),
              running.size());
  if (!d.episodes.empty()) {
    PrintDistribution("utilization", du, "%.4f");
    PrintDistribution("items packed", dp, "%.2f");
    PrintDistribution("return", dr, "%.4f");
  }
  std::printf("%-16s %s\n", "config",
              config.is_discarded() ? d.config_json.c_str() : config.dump().c_str());
  return 0;
}

int Verify(const ReplayOptions& o) {
  StatusOr<train::ReplayData> data = train::ReadReplay(o.file);
  if (!data.ok()) return Fail(data.status());
  StatusOr<train::ReplayVerification> v = train::VerifyReplay(*data);
  if (!v.ok()) return Fail(InvalidArgument("replay " + o.file + ": " + v.status().message()));
  if (!v->ok) return Fail(DataLoss("replay " + o.file + ": " + v->first_mismatch));
  std::printf(
      "replay %s: OK: %lld finished episodes (placements, rewards and final utilization) and "
      "%lld running episodes re-simulated, %lld transitions match",
      o.file.c_str(), static_cast<long long>(v->episodes_checked),
      static_cast<long long>(v->partial_episodes), static_cast<long long>(v->transitions_checked));
  if (v->skipped_episodes > 0)
    std::printf(" (%lld running episodes not checked: the config has no \"seed\")",
                static_cast<long long>(v->skipped_episodes));
  std::printf("\n");
  return 0;
}

int Render(const ReplayOptions& o) {
#ifdef PACKTREE_REPLAY_RENDER
  StatusOr<train::ReplayData> data = train::ReadReplay(o.file);
  if (!data.ok()) return Fail(data.status());
  const train::ReplayData& d = *data;
  const std::vector<int64_t> ts = EpisodeTransitions(d, o.episode);
  if (ts.empty())
    return Fail(
        NotFound("replay " + o.file + ": no transitions of episode " + std::to_string(o.episode)));
  const auto outside = [&](int64_t t, const char* what) {
    return Fail(DataLoss("replay " + o.file + ": episode " + std::to_string(o.episode) + " step " +
                         std::to_string(d.step[t]) + ": " + what + " lies outside the bin"));
  };
  std::vector<Box3> boxes;
  int64_t decision = -1;  // the transition of --step
  for (int64_t t : ts) {
    if (d.step[t] == o.step) {
      decision = t;
      break;
    }
    if (!InsideBin(d.placement[t], d.bin)) return outside(t, "the placement");
    boxes.push_back(d.placement[t]);
  }
  cv::Mat panel;
  if (o.step < 0) {
    panel = render::RenderEpisode(d.bin, boxes, render::EpisodeCaption(o.episode, d.bin, boxes));
  } else {
    if (decision < 0)
      return Fail(NotFound("replay " + o.file + ": episode " + std::to_string(o.episode) +
                           " has no stored step " + std::to_string(o.step)));
    std::vector<render::Leaf> leaves;
    for (int32_t i = 0; i < d.num_candidates[decision]; ++i) {
      const int64_t row = d.cand_begin[decision] + i;
      const Box3 b = d.candidate(row);
      if (!InsideBin(b, d.bin)) return outside(decision, "a leaf");
      leaves.push_back({b, d.cand_source[row] != static_cast<uint8_t>(CandidateSource::kScheme),
                        i == d.action[decision]});
    }
    panel = render::RenderDecision(d.bin, boxes, leaves,
                                   "episode " + std::to_string(o.episode) + " step " +
                                       std::to_string(o.step) + ": " +
                                       std::to_string(boxes.size()) + " boxes packed, " +
                                       std::to_string(leaves.size()) + " leaves for the next item");
  }
  if (!cv::imwrite(o.out, panel)) return Fail(IoError("cannot write " + o.out));
  std::printf("wrote %s (episode %lld, %zu boxes%s)\n", o.out.c_str(),
              static_cast<long long>(o.episode), boxes.size(),
              o.step >= 0 ? ", the leaves of the next decision" : "");
  return 0;
#else
  return Fail(FailedPrecondition(
      "replay render: this build has no packing renderer (no OpenCV: PACKTREE_WITH_OPENCV=OFF)"));
#endif
}

// The files of the set: each argument as given, a folder as its replay*.h5 in name order.
StatusOr<std::vector<std::string>> ReplaySet(const std::vector<std::string>& args) {
  std::vector<std::string> files;
  for (const std::string& a : args) {
    std::error_code ec;
    if (!std::filesystem::is_directory(a, ec)) {
      files.push_back(a);
      continue;
    }
    std::vector<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(a, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("replay", 0) == 0 && e.path().extension() == ".h5")
        found.push_back(e.path().string());
    }
    if (ec) return IoError(a + ": cannot list the folder: " + ec.message());
    if (found.empty()) return NotFound(a + ": no replay*.h5 in this folder");
    std::sort(found.begin(), found.end());
    files.insert(files.end(), found.begin(), found.end());
  }
  return files;
}

// Inspect or Verify on every file of the set: all are run, the exit code is the first failure's.
// inspect --json prints one object for one file, an array for several.
int OnSet(const ReplayOptions& o, bool verify) {
  StatusOr<std::vector<std::string>> files = ReplaySet(o.files);
  if (!files.ok()) return Fail(files.status());
  if (o.episode >= 0 && files->size() != 1)
    return Fail(
        InvalidArgument("replay inspect --episode: give one file (episode ids are per "
                        "file; each rank numbers its own)"));
  const bool array = !verify && o.json && files->size() > 1;
  nlohmann::json all = nlohmann::json::array();
  int code = 0;
  for (const std::string& f : *files) {
    ReplayOptions one = o;
    one.file = f;
    nlohmann::json j;
    const int c = verify ? Verify(one) : Inspect(one, array ? &j : nullptr);
    if (array && c == 0) all.push_back(std::move(j));
    if (code == 0) code = c;
  }
  if (array) std::printf("%s\n", all.dump(2).c_str());
  if (verify && files->size() > 1)
    std::printf("%zu replay files: %s\n", files->size(), code == 0 ? "all OK" : "NOT all OK");
  return code;
}

}  // namespace

void AddReplayCommand(CLI::App& app, std::function<int()>& run) {
  auto* replay = app.add_subcommand("replay", "Inspect, verify and render replay files");
  replay->require_subcommand(1);
  auto o = std::make_shared<ReplayOptions>();

  auto* inspect = replay->add_subcommand("inspect", "Summary of a replay file, or one episode");
  inspect->add_option("files", o->files, "Replay files (HDF5), or folders of replay*.h5")
      ->required();
  inspect->add_option("--episode", o->episode, "Show this episode's transitions");
  inspect->add_flag("--json", o->json, "Machine-readable output");
  inspect->callback([o, &run] { run = [o] { return OnSet(*o, false); }; });

  auto* verify = replay->add_subcommand(
      "verify", "Re-simulate every stored episode with the core environment and compare");
  verify->add_option("files", o->files, "Replay files (HDF5), or folders of replay*.h5")
      ->required();
  verify->callback([o, &run] { run = [o] { return OnSet(*o, true); }; });

  auto* render = replay->add_subcommand("render", "Picture of one stored episode (PNG)");
  render->add_option("file", o->file, "Replay file (HDF5)")->required();
  render->add_option("--episode", o->episode, "Episode id")->required();
  render->add_option("--out", o->out, "Output image (.png)")->required();
  render->add_option("--step", o->step,
                     "Draw the decision at this step: its leaves (scheme blue, proposals orange) "
                     "and the chosen one (green)");
  render->callback([o, &run] { run = [o] { return Render(*o); }; });
}

}  // namespace packtree::cli
