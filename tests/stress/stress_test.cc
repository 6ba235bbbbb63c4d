// Random stress run: many random environment steps over every named setting x candidate scheme x
// stability rule, stepped through rollout::EnvBatch (auto-reset, per-episode seeds, observation
// writer), with
//   - every step checked by the independent checker (tests/core/checker.h): the chosen candidate
//     is placed into a per-slot Checker, which reports sequence, orientation, containment,
//     overlap, landing and stability violations (pct-massflow: the whole pile re-checked);
//   - every step's reward (when reward.beta == 0: alpha x placed volume / bin volume) and the
//     observation's row counts (boxes = placed so far, candidates = offered) checked;
//   - every finished episode checked as a whole: its length and utilization as EnvBatch reports
//     them against the checker's, and, on bins of at most 16 units a side where the scheme is
//     complete (FC at stride 1; EMS, EV, CP under stability none), that the checker's brute force
//     finds no feasible placement for the item that ended it (EP under stability none: counted);
//   - every episode (finished or still running at the end) replayed alone with
//     rollout::ReplayEpisode on a fresh core Environment: the same placements, bit for bit.
//
// Budget: PACKTREE_STRESS_STEPS (or --steps N) total steps, split evenly over the combinations;
// default kDefaultSteps (CI). PACKTREE_STRESS_SEED (or --seed S) picks the run seed (default 1).
// Combinations run in parallel on oneTBB (one serial EnvBatch each). Prints one totals line.
#include <gtest/gtest.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/environment.h"
#include "core/random.h"
#include "core/setting.h"
#include "rollout/env_batch.h"
#include "tests/core/checker.h"

namespace packtree {
namespace {

constexpr int64_t kDefaultSteps = 1'000'000;
constexpr int32_t kBatch = 16;
constexpr int kMaxReported = 20;  // failure messages kept in full

int64_t g_steps_budget = kDefaultSteps;
uint64_t g_seed = 1;

const std::vector<std::string> kSchemes = {"ems", "ev", "ep", "cp", "fc"};
const std::vector<std::string> kRules = {"none", "zhao-area", "pct-massflow", "com-hull"};

struct Combo {
  std::string name, scheme, rule;
  std::string Label() const { return name + " scheme=" + scheme + " stability=" + rule; }
};

struct Totals {
  std::atomic<int64_t> steps{0}, episodes{0}, finished{0}, replays{0}, end_checks{0};
  std::atomic<int64_t> incomplete_ends{0};  // EP under stability none, feasible position left
  std::atomic<int64_t> violations{0}, borderline{0};
};
Totals g_totals;
std::mutex g_messages_mutex;
std::vector<std::string> g_messages;

void Report(const std::string& message) {
  g_totals.violations.fetch_add(1);
  std::lock_guard<std::mutex> lock(g_messages_mutex);
  if (static_cast<int>(g_messages.size()) < kMaxReported) g_messages.push_back(message);
}

std::string Box(const Box3& b) { return testing::BoxString(b); }

std::string ActionsString(const std::vector<int32_t>& a) {
  std::string s;
  for (size_t i = 0; i < a.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(a[i]);
  }
  return s;
}

// One slot's episode as seen by the harness.
struct Slot {
  int64_t episode_id = -1;
  std::unique_ptr<testing::Checker> checker;
  std::vector<int32_t> actions;
  std::vector<Box3> placements;
  Box3 chosen;
  bool flagged = false;  // a violation was reported for this episode already
};

class ComboRun {
 public:
  ComboRun(const Combo& combo, const Setting& setting, int64_t steps)
      : combo_(combo), setting_(setting), steps_(steps) {}

  void Run() {
    rollout::EnvBatchOptions opt;
    opt.batch_size = kBatch;
    opt.seed = g_seed;
    opt.parallel = false;  // the combinations run in parallel instead
    rollout::EnvBatch batch(setting_, opt);
    if (Status st = batch.Reset(); !st.ok()) {
      Report(combo_.Label() + ": EnvBatch::Reset: " + st.message());
      return;
    }
    std::vector<Slot> slots(kBatch);
    for (int32_t b = 0; b < kBatch; ++b) Start(batch, b, &slots[b]);
    std::vector<int32_t> actions(kBatch);
    Rng pick(g_seed ^ 0x5717E55ull, Hash(combo_.Label()));
    const int32_t longest = std::max({setting_.bin.l, setting_.bin.w, setting_.bin.h});
    const bool small = longest <= 16;
    // Complete schemes (SchemeIsComplete, also asserted by core_conformance_test). The stress run
    // found the incomplete endings under stability none: EP's (a feasible non-extreme-point
    // position left, docs/reliability.md) and the gripper rule's under EMS and CP (room for the
    // fingers between two corners); they are counted, not failed.
    complete_ = testing::SchemeIsComplete(setting_);
    count_incomplete_ = !complete_ && setting_.stability == StabilityRule::kNone;
    const double bin_volume = static_cast<double>(setting_.BinVolume());

    int64_t done_steps = 0;
    while (done_steps < steps_) {
      for (int32_t b = 0; b < kBatch; ++b) {
        const Environment& env = batch.env(b);
        const CandidateSet& c = env.candidates();
        if (c.n <= 0 || env.done()) {
          Report(Where(slots[b]) + ": live slot without candidates");
          return;
        }
        actions[b] = static_cast<int32_t>(pick.Below(c.n));
        slots[b].chosen = c.placement(actions[b]);
      }
      if (Status st = batch.Step(actions.data()); !st.ok()) {
        Report(combo_.Label() + ": EnvBatch::Step: " + st.message());
        return;
      }
      std::vector<rollout::EpisodeStats> finished = batch.TakeFinished();
      size_t next_finished = 0;
      const model::BatchObservation& obs = batch.observation();
      for (int32_t b = 0; b < kBatch; ++b) {
        Slot& s = slots[b];
        s.actions.push_back(actions[b]);
        s.placements.push_back(s.chosen);
        const testing::StepCheck check = s.checker->Place(s.chosen);
        g_totals.borderline.fetch_add(static_cast<int64_t>(check.borderline.size()));
        if (!check.ok())
          Flag(s, "step " + std::to_string(s.placements.size() - 1) + " " + Box(s.chosen) + ": " +
                      check.ToString());
        if (setting_.reward.beta == 0.0) {
          const double want =
              setting_.reward.alpha * static_cast<double>(s.chosen.Volume()) / bin_volume;
          const double got = batch.rewards()[b];
          if (std::abs(got - want) > 1e-5 * std::max(1.0, std::abs(want)))
            Flag(s, "reward " + std::to_string(got) + " != " + std::to_string(want));
        }
        ++done_steps;
        if (batch.dones()[b]) {
          if (next_finished >= finished.size() ||
              finished[next_finished].episode_id != s.episode_id) {
            Flag(s, "done but TakeFinished does not report this episode next");
          } else {
            Finish(s, finished[next_finished], small);
            ++next_finished;
          }
          Start(batch, b, &s);
        }
        // The observation row counts for the (possibly new) state of the slot.
        const Environment& env = batch.env(b);
        const int32_t rows_boxes = obs.box_offsets[b + 1] - obs.box_offsets[b];
        const int32_t rows_cands = obs.cand_offsets[b + 1] - obs.cand_offsets[b];
        if (rows_boxes != env.num_packed() || rows_cands != env.candidates().n)
          Flag(s, "observation rows " + std::to_string(rows_boxes) + "/" +
                      std::to_string(rows_cands) + " for " + std::to_string(env.num_packed()) +
                      " boxes / " + std::to_string(env.candidates().n) + " candidates");
      }
      if (next_finished != finished.size())
        Report(combo_.Label() + ": TakeFinished reports more episodes than dones");
    }
    g_totals.steps.fetch_add(done_steps);
    // Episodes still running: their prefix replays alone as well.
    for (Slot& s : slots) Replay(s);
  }

 private:
  static uint64_t Hash(const std::string& s) {
    uint64_t h = 1469598103934665603ull;
    for (char c : s) h = (h ^ static_cast<uint8_t>(c)) * 1099511628211ull;
    return h;
  }

  std::string Where(const Slot& s) const {
    std::string w = "[";
    w += combo_.Label();
    w += ", seed ";
    w += std::to_string(g_seed);
    w += ", episode ";
    w += std::to_string(s.episode_id);
    w += "]";
    return w;
  }

  void Flag(Slot& s, const std::string& what) {
    if (s.flagged) {
      g_totals.violations.fetch_add(1);
      return;
    }
    s.flagged = true;
    std::string m = Where(s);
    m += ' ';
    m += what;
    m += "\n  reproduce: rollout::ReplayEpisode(setting, ";
    m += std::to_string(g_seed);
    m += ", ";
    m += std::to_string(s.episode_id);
    m += ", {";
    m += ActionsString(s.actions);
    m += "})";
    Report(m);
  }

  void Start(const rollout::EnvBatch& batch, int32_t b, Slot* s) {
    s->episode_id = batch.episode_id(b);
    s->checker = std::make_unique<testing::Checker>(setting_, batch.env(b).items());
    s->actions.clear();
    s->placements.clear();
    s->flagged = false;
    g_totals.episodes.fetch_add(1);
  }

  void Finish(Slot& s, const rollout::EpisodeStats& stats, bool small) {
    g_totals.finished.fetch_add(1);
    if (stats.num_packed != static_cast<int32_t>(s.placements.size()))
      Flag(s, "EnvBatch reports " + std::to_string(stats.num_packed) + " packed, the harness saw " +
                  std::to_string(s.placements.size()) + " steps");
    s.checker->CheckUtilization(stats.utilization);
    const testing::CheckReport& report = s.checker->report();
    // Step violations were flagged as they happened; only the utilization is new here.
    for (const testing::Violation& v : report.violations)
      if (v.kind == testing::ViolationKind::kUtilization) Flag(s, v.ToString());
    const int32_t n = s.checker->num_placed();
    if (small && (complete_ || count_incomplete_) && n < static_cast<int32_t>(ItemsOf(s).size())) {
      g_totals.end_checks.fetch_add(1);
      if (s.checker->HasFeasiblePlacement()) {
        if (complete_) {
          Flag(s, "episode ended at item " + std::to_string(n) +
                      " but the checker finds a feasible placement (complete scheme)");
        } else {
          g_totals.incomplete_ends.fetch_add(1);
        }
      }
    }
    Replay(s);
  }

  const ItemSequence& ItemsOf(const Slot& s) {
    // The checker holds its own copy; regenerate for the end check (cheap next to the checker).
    items_scratch_ = *GenerateSequence(setting_, g_seed, static_cast<uint64_t>(s.episode_id));
    return items_scratch_;
  }

  void Replay(Slot& s) {
    if (s.actions.empty()) return;
    g_totals.replays.fetch_add(1);
    StatusOr<std::vector<Box3>> again =
        rollout::ReplayEpisode(setting_, g_seed, s.episode_id, s.actions);
    if (!again.ok()) {
      Flag(s, "ReplayEpisode failed: " + again.status().message());
      return;
    }
    if (*again != s.placements) {
      size_t k = 0;
      while (k < again->size() && k < s.placements.size() && (*again)[k] == s.placements[k]) ++k;
      Flag(s, "replayed alone, the episode differs at step " + std::to_string(k) + " (" +
                  std::to_string(again->size()) + " vs " + std::to_string(s.placements.size()) +
                  " placements)");
    }
  }

  Combo combo_;
  Setting setting_;
  int64_t steps_;
  bool complete_ = false, count_incomplete_ = false;
  ItemSequence items_scratch_;
};

TEST(Stress, RandomStepsPassTheCheckerAndReplayAlone) {
  std::vector<Combo> combos;
  for (const std::string& name : NamedSettingNames())
    for (const std::string& scheme : kSchemes)
      for (const std::string& rule : kRules) combos.push_back({name, scheme, rule});
  std::vector<Setting> settings(combos.size());
  for (size_t i = 0; i < combos.size(); ++i) {
    auto s = NamedSetting(combos[i].name);
    ASSERT_TRUE(s.ok()) << s.status().message();
    settings[i] = *s;
    ASSERT_TRUE(ApplyOverride(settings[i], "scheme=" + combos[i].scheme).ok());
    ASSERT_TRUE(ApplyOverride(settings[i], "stability=" + combos[i].rule).ok());
    ASSERT_TRUE(settings[i].Validate().ok()) << combos[i].Label();
  }
  const int64_t n = static_cast<int64_t>(combos.size());
  // Whole batches: each combination runs ceil(budget / n / B) batch steps.
  const int64_t per_combo = std::max<int64_t>(kBatch, (g_steps_budget + n - 1) / n);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> combo_seconds(combos.size());
  tbb::parallel_for(int64_t{0}, n, [&](int64_t i) {
    const auto c0 = std::chrono::steady_clock::now();
    ComboRun(combos[i], settings[i], per_combo).Run();
    combo_seconds[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
  });
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "[stress totals] seed %llu, %lld combinations, %lld steps checked, %lld episodes (%lld "
      "finished, %lld end-of-episode brute-force checks, %lld EP/none endings with a feasible "
      "position left), %lld replayed alone, %lld violations, %lld borderline decisions, %.1f s "
      "(%.0f steps/s)\n",
      (unsigned long long)g_seed, (long long)n, (long long)g_totals.steps.load(),
      (long long)g_totals.episodes.load(), (long long)g_totals.finished.load(),
      (long long)g_totals.end_checks.load(), (long long)g_totals.incomplete_ends.load(),
      (long long)g_totals.replays.load(), (long long)g_totals.violations.load(),
      (long long)g_totals.borderline.load(), seconds,
      g_totals.steps.load() / std::max(seconds, 1e-9));
  std::vector<size_t> order(combos.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return combo_seconds[a] > combo_seconds[b]; });
  std::printf("[stress slowest]");
  for (size_t k = 0; k < 5 && k < order.size(); ++k)
    std::printf(" %s %.1fs;", combos[order[k]].Label().c_str(), combo_seconds[order[k]]);
  std::printf("\n");
  std::fflush(stdout);
  for (const std::string& m : g_messages) ADD_FAILURE() << m;
  EXPECT_EQ(g_totals.violations.load(), 0);
  EXPECT_GE(g_totals.steps.load(), g_steps_budget);
}

}  // namespace
}  // namespace packtree

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (const char* e = std::getenv("PACKTREE_STRESS_STEPS"))
    packtree::g_steps_budget = std::atoll(e);
  if (const char* e = std::getenv("PACKTREE_STRESS_SEED"))
    packtree::g_seed = std::strtoull(e, nullptr, 10);
  for (int i = 1; i + 1 < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--steps")
      packtree::g_steps_budget = std::atoll(argv[++i]);
    else if (a == "--seed")
      packtree::g_seed = std::strtoull(argv[++i], nullptr, 10);
  }
  if (packtree::g_steps_budget <= 0) {
    std::fprintf(stderr, "stress: the step budget must be positive\n");
    return 2;
  }
  return RUN_ALL_TESTS();
}
