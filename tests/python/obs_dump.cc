// The C++ side of tests/python/test_env_batch.py: steps a rollout::EnvBatch with the test's
// deterministic action rule and writes its last observation, rewards, dones and the finished
// episodes as raw little-endian arrays, one file per field, for the module's output to be
// compared with. With a checkpoint, also model::NetworkPolicy's decision for every slot's last
// state (policy_actions), for packtree.load_policy(...).act.
//   python_obs_dump SETTING NUM_ENVS SEED STEPS OUT_DIR [CHECKPOINT.h5]
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "core/setting.h"
#include "model/network_policy.h"
#include "rollout/env_batch.h"

namespace {

template <typename T>
void Write(const std::string& dir, const std::string& name, const T* data, size_t n) {
  std::ofstream out(dir + "/" + name + ".bin", std::ios::binary);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
}

int Fail(const packtree::Status& st) {
  std::fprintf(stderr, "python_obs_dump: %s\n", st.message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace packtree;
  if (argc != 6 && argc != 7) {
    std::fprintf(stderr, "usage: python_obs_dump SETTING NUM_ENVS SEED STEPS OUT_DIR [CKPT]\n");
    return 2;
  }
  StatusOr<Setting> setting = ResolveSetting(argv[1], {});
  if (!setting.ok()) return Fail(setting.status());
  rollout::EnvBatchOptions options;
  options.batch_size = std::atoi(argv[2]);
  options.seed = std::strtoull(argv[3], nullptr, 10);
  const int steps = std::atoi(argv[4]);
  const std::string dir = argv[5];
  rollout::EnvBatch batch(*setting, options);
  if (Status st = batch.Reset(); !st.ok()) return Fail(st);
  std::vector<int32_t> actions(options.batch_size);
  std::vector<rollout::EpisodeStats> finished;
  for (int k = 0; k < steps; ++k) {
    // The test's rule: a spread of candidate indices that depends on the slot and the step.
    for (int32_t b = 0; b < batch.size(); ++b)
      actions[b] = (7 * b + 3 * k) % batch.env(b).candidates().n;
    if (Status st = batch.Step(actions.data()); !st.ok()) return Fail(st);
    for (const auto& f : batch.TakeFinished()) finished.push_back(f);
  }
  const model::BatchObservation& o = batch.observation();
  const size_t b = o.num_states;
  Write(dir, "node_offsets", o.node_offsets.data(), b + 1);
  Write(dir, "box_offsets", o.box_offsets.data(), b + 1);
  Write(dir, "cand_offsets", o.cand_offsets.data(), b + 1);
  Write(dir, "box_features", o.box_features.data(), size_t(o.num_boxes) * model::kBoxFeatures);
  Write(dir, "box_node", o.box_node.data(), o.num_boxes);
  Write(dir, "cand_features", o.cand_features.data(), size_t(o.num_candidates) * o.cand_dim);
  Write(dir, "cand_node", o.cand_node.data(), o.num_candidates);
  Write(dir, "cand_source", o.cand_source.data(), o.num_candidates);
  Write(dir, "item_features", o.item_features.data(), b * model::kItemFeatures);
  Write(dir, "item_node", o.item_node.data(), b);
  Write(dir, "positions", o.positions.data(), size_t(o.num_nodes) * 3);
  Write(dir, "rewards", batch.rewards(), b);
  Write(dir, "dones", batch.dones(), b);
  std::vector<int64_t> ids;
  std::vector<double> utilization;
  for (const auto& f : finished) {
    ids.push_back(f.episode_id);
    utilization.push_back(f.utilization);
  }
  Write(dir, "finished_episode_id", ids.data(), ids.size());
  Write(dir, "finished_utilization", utilization.data(), utilization.size());
  if (argc == 7) {
    StatusOr<std::unique_ptr<Policy>> policy = model::LoadNetworkPolicy(argv[6], *setting);
    if (!policy.ok()) return Fail(policy.status());
    std::vector<int32_t> decided(b);
    Workspace workspace(*setting);
    for (size_t s = 0; s < b; ++s) {
      Rng rng(1);
      decided[s] = (*policy)->Decide(batch.BindWorkspace(s, &workspace), rng).candidate;
    }
    Write(dir, "policy_actions", decided.data(), b);
  }
  return 0;
}
