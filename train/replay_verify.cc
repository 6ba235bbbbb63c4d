// VerifyReplay: re-simulates every stored episode and compares it with the file.
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/environment.h"
#include "rollout/env_batch.h"
#include "train/internal/replay_schema.h"
#include "train/replay_io.h"

namespace packtree::train {

using namespace internal;  // NOLINT: the file layout's names

namespace {

std::string Show(const Box3& b) {
  char s[96];
  std::snprintf(s, sizeof s, "(x=%d y=%d z=%d l=%d w=%d h=%d)", b.x, b.y, b.z, b.l, b.w, b.h);
  return s;
}

}  // namespace

StatusOr<ReplayVerification> VerifyReplay(const ReplayData& d) {
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, SettingFromConfigJson(d.config_json));
  std::optional<uint64_t> run_seed;
  {
    nlohmann::json config = nlohmann::json::parse(d.config_json, nullptr, false);
    if (config.contains("seed") && config["seed"].is_number_unsigned())
      run_seed = config["seed"].get<uint64_t>();
  }
  if (!(setting.bin == d.bin)) return InvalidArgument("the config's setting has another bin");

  std::map<int64_t, std::vector<int64_t>> by_episode;  // episode id -> transitions, sorted by id
  for (int64_t t = 0; t < d.size(); ++t) by_episode[d.episode_id[t]].push_back(t);
  std::map<int64_t, const EpisodeRecord*> records;
  for (const auto& r : d.episodes) {
    if (!records.emplace(r.episode_id, &r).second)
      return DataLoss("episode " + std::to_string(r.episode_id) + " has two records");
    by_episode[r.episode_id];  // an episode that ended before its first step has no transitions
  }

  ReplayVerification v;
  auto fail = [&](int64_t e, int64_t step, const std::string& what) {
    v.ok = false;
    v.first_mismatch = "episode " + std::to_string(e) +
                       (step >= 0 ? " step " + std::to_string(step) : std::string()) + ": " + what;
    return v;
  };
  Environment env(setting);
  std::vector<Box3> proposals;  // per step: the stored proposer rows
  std::vector<AdmitResult> admitted;
  for (auto& [e, ts] : by_episode) {
    std::stable_sort(ts.begin(), ts.end(),
                     [&](int64_t a, int64_t b) { return d.step[a] < d.step[b]; });
    for (size_t k = 0; k < ts.size(); ++k)
      if (d.step[ts[k]] != static_cast<int32_t>(k))
        return fail(
            e, static_cast<int64_t>(k),
            "stored steps are not 0, 1, 2, ... (found step " + std::to_string(d.step[ts[k]]) + ")");
    auto rec = records.find(e);
    const EpisodeRecord* record = rec == records.end() ? nullptr : rec->second;
    if (!record && !run_seed) {
      ++v.skipped_episodes;  // no seed to rebuild the interception with
      continue;
    }
    const uint64_t seed = record ? record->seed : *run_seed;
    if (ts.empty()) {
      if (record->num_packed != 0)
        return fail(e, -1,
                    "record says " + std::to_string(record->num_packed) +
                        " items packed but no transitions are stored");
      ++v.episodes_checked;
      continue;
    }
    ItemSequence items;
    for (int64_t t : ts) items.push_back(d.item[t]);
    Status reset = env.Reset(items, EpisodeSeed(seed, e));
    if (!reset.ok()) return fail(e, 0, "cannot start the episode: " + reset.message());
    for (size_t k = 0; k < ts.size(); ++k) {
      const int64_t t = ts[k];
      const int64_t step = static_cast<int64_t>(k);
      if (env.done()) return fail(e, step, "the environment ended the episode before this step");
      const PackingState& st = env.state();
      if (st.num_boxes() != d.num_boxes[t])
        return fail(e, step,
                    "stored " + std::to_string(d.num_boxes[t]) +
                        " placed boxes, re-simulation has " + std::to_string(st.num_boxes()));
      for (int32_t i = 0; i < st.num_boxes(); ++i) {
        const Box3 got{st.box_x()[i], st.box_y()[i], st.box_z()[i],
                       st.box_l()[i], st.box_w()[i], st.box_h()[i]};
        const Box3 stored = d.box(d.box_begin[t] + i);
        if (!(got == stored))
          return fail(e, step,
                      "placed box " + std::to_string(i) + ": stored " + Show(stored) +
                          ", re-simulated " + Show(got));
      }
      // Proposals (rows whose source is not the scheme) are inputs of the step that re-simulation
      // cannot derive: they are offered again after the scheme's candidates, as the proposer
      // offered them, and each must be admitted.
      proposals.clear();
      for (int32_t i = 0; i < d.num_candidates[t]; ++i) {
        const int64_t row = d.cand_begin[t] + i;
        if (d.cand_source[row] != static_cast<uint8_t>(CandidateSource::kScheme))
          proposals.push_back(d.candidate(row));
      }
      if (!proposals.empty()) {
        admitted.assign(proposals.size(), AdmitResult::kAdmitted);
        const int32_t np = static_cast<int32_t>(proposals.size());
        StatusOr<int32_t> n =
            env.AdmitCandidates(proposals.data(), np, CandidateSource::kProposer, admitted.data());
        if (!n.ok())
          return fail(e, step, "cannot offer the stored proposals: " + n.status().message());
        for (int32_t i = 0; i < np; ++i)
          if (admitted[i] != AdmitResult::kAdmitted)
            return fail(e, step,
                        "stored proposal " + Show(proposals[i]) + " is not admitted (" +
                            ToString(admitted[i]) + ")");
      }
      const CandidateSet& c = env.candidates();
      if (c.n != d.num_candidates[t])
        return fail(e, step,
                    "stored " + std::to_string(d.num_candidates[t]) +
                        " candidates, re-simulation has " + std::to_string(c.n));
      for (int32_t i = 0; i < c.n; ++i) {
        const int64_t row = d.cand_begin[t] + i;
        if (!(c.placement(i) == d.candidate(row)) || c.orientation[i] != d.cand_orientation[row])
          return fail(e, step,
                      "candidate " + std::to_string(i) + ": stored " + Show(d.candidate(row)) +
                          ", re-simulated " + Show(c.placement(i)));
        if (c.source[i] != d.cand_source[row])
          return fail(e, step,
                      "candidate " + std::to_string(i) + ": stored source " +
                          std::to_string(d.cand_source[row]) + ", re-simulated " +
                          std::to_string(c.source[i]));
        if (c.support[i] != d.cand_support[row] || c.gap[i] != d.cand_gap[row]) {
          char s[160];
          std::snprintf(s, sizeof s,
                        "candidate %d: stored support %.9g gap %.9g, re-simulated support %.9g "
                        "gap %.9g",
                        i, d.cand_support[row], d.cand_gap[row], c.support[i], c.gap[i]);
          return fail(e, step, s);
        }
      }
      const int32_t a = d.action[t];
      if (a < 0 || a >= c.n)
        return fail(e, step,
                    "stored action " + std::to_string(a) + " is not a candidate index (" +
                        std::to_string(c.n) + " candidates)");
      if (!(c.placement(a) == d.placement[t]))
        return fail(e, step,
                    "placement mismatch: expected " + Show(d.placement[t]) + " (stored), action " +
                        std::to_string(a) + " selects " + Show(c.placement(a)));
      StatusOr<StepResult> r = env.Step(a);
      if (!r.ok()) return fail(e, step, "step failed: " + r.status().message());
      if (static_cast<float>(r->reward) != d.reward[t]) {
        char s[128];
        std::snprintf(s, sizeof s, "reward mismatch: stored %.9g, re-simulated %.9g", d.reward[t],
                      static_cast<float>(r->reward));
        return fail(e, step, s);
      }
      // The last stored step of a running episode exhausts the stored items: done is expected
      // from the re-simulation there but was not stored.
      const bool last = k + 1 == ts.size();
      // Scheme none (the diffusion-only arm): an episode ends when no proposal for the next item
      // was admitted, which the stored steps do not contain: the stored done of its last step
      // stands for that end.
      if (last && d.done[t] && !r->done && env.setting().scheme == CandidateScheme::kNone &&
          env.EndWithoutLeaves()) {
        ++v.transitions_checked;
        continue;
      }
      if (record || !last) {
        if (static_cast<bool>(d.done[t]) != r->done)
          return fail(e, step,
                      std::string("done mismatch: stored ") + (d.done[t] ? "1" : "0") +
                          ", re-simulated " + (r->done ? "1" : "0"));
      }
      ++v.transitions_checked;
    }
    if (record) {
      if (env.num_packed() != record->num_packed)
        return fail(e, -1,
                    "record says " + std::to_string(record->num_packed) +
                        " items packed, re-simulation packed " + std::to_string(env.num_packed()));
      if (env.utilization() != record->utilization) {
        char s[160];
        std::snprintf(s, sizeof s, "final utilization mismatch: record %.17g, re-simulated %.17g",
                      record->utilization, env.utilization());
        return fail(e, -1, s);
      }
      ++v.episodes_checked;
    } else {
      ++v.partial_episodes;
    }
  }
  return v;
}

}  // namespace packtree::train
