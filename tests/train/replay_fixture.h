// A ReplayBuffer filled by EnvBatch + RandomBatchPolicy, the stand-in for the trainer's rollouts
// until `packtree train` lands: tests, benchmarks and the demo files use it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "core/setting.h"
#include "core/status.h"
#include "tests/model/files.h"
#include "train/replay_buffer.h"

namespace packtree::train::testing {

struct RandomRunOptions {
  std::string setting = "pct-s1";
  int32_t batch = 16;  // B
  int32_t steps = 64;  // batch steps (B transitions each)
  uint64_t seed = 7;   // run seed (EnvBatch) and policy seed
  bool parallel = false;
  // Before every step each slot is offered one feasible placement that is not among its
  // candidates (the brute-force oracle's first), admitted as a proposer candidate, so that the
  // run holds rows of both sources and the random policy sometimes picks a proposal.
  bool offer_proposals = false;
};

struct RandomRun {
  Setting setting;
  std::string config_json;  // {"batch","overrides","policy","seed","setting","steps"}
  std::unique_ptr<ReplayBuffer> buffer;
};

// Steps the batch `steps` times, appending every slot before each step, setting outcomes after
// it and recording finished episodes. `after_step(k, run)` (optional) runs after batch step k.
StatusOr<RandomRun> FillWithRandomPolicy(
    const RandomRunOptions& options,
    const std::function<Status(int32_t, RandomRun&)>& after_step = {});

// The file helpers of the model layer's tests, for the tests of train/ as well.
using model::testing::ReadBytes;
using model::testing::TempDir;

}  // namespace packtree::train::testing
