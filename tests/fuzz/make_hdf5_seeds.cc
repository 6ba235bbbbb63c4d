// Writes the HDF5 seed inputs of the checkpoint and replay_io fuzz targets:
//   cmake --build build --target fuzz_make_hdf5_seeds && build/tests/fuzz/fuzz_make_hdf5_seeds
//   tests/fuzz/corpus
// (two small checkpoints, and replay files of 2 x 6 random steps on pct-s1 and zhao-cut2, the
// pct-s1 one with proposer candidates as well).
#include <cstdio>

#include "model/checkpoint.h"
#include "tests/train/replay_fixture.h"
#include "train/replay_io.h"
using namespace packtree;
using namespace packtree::train;
using namespace packtree::model;
int main(int argc, char** argv) {
  std::string out = argv[1];
  Checkpoint c;
  c.config_json = "{\"setting\":\"pct-s1\"}";
  c.param_names = {"w", "b"};
  c.param_rows = {3, 1};
  c.param_cols = {2, 2};
  c.params = {1, 2, 3, 4, 5, 6, 0.5f, -0.5f};
  c.adam_m.assign(8, 0.1f);
  c.adam_v.assign(8, 0.2f);
  c.adam_step = 3;
  c.env_steps = 100;
  c.updates = 2;
  c.episodes = 5;
  c.best_validation = 0.5;
  c.rng_state = {1, 2, 3, 4};
  c.slot_episodes = {7, 0};
  c.slot_actions = {{1, 2}, {}};
  c.wall_ms = 1000;
  Status s = SaveCheckpoint(out + "/checkpoint/small.h5", c);
  printf("ckpt %s\n", s.ToString().c_str());
  Checkpoint e;
  e.param_names = {"w", "b"};
  e.param_rows = {3, 1};
  e.param_cols = {2, 2};
  e.params.assign(8, 0.f);
  s = SaveCheckpoint(out + "/checkpoint/no_adam.h5", e);
  printf("ckpt2 %s\n", s.ToString().c_str());
  for (auto [name, setting] :
       {std::pair{"pct_s1", "pct-s1"}, std::pair{"zhao_cut2", "zhao-cut2"}}) {
    train::testing::RandomRunOptions o;
    o.setting = setting;
    o.offer_proposals = o.setting == "pct-s1";
    o.batch = 2;
    o.steps = 6;
    auto run = train::testing::FillWithRandomPolicy(o);
    if (!run.ok()) {
      printf("run %s\n", run.status().message().c_str());
      return 1;
    }
    auto w =
        ReplayWriter::Open(out + "/replay_io/" + name + ".h5", run->config_json, run->setting.bin);
    if (!w.ok()) {
      printf("open %s\n", w.status().message().c_str());
      return 1;
    }
    s = (*w)->Append(*run->buffer);
    printf("append %s\n", s.ToString().c_str());
    s = (*w)->Close();
    printf("close %s\n", s.ToString().c_str());
    auto back = ReadReplay(out + "/replay_io/" + name + ".h5");
    printf("read %s %lld\n", back.ok() ? "ok" : back.status().message().c_str(),
           back.ok() ? (long long)back->size() : 0LL);
  }
}
