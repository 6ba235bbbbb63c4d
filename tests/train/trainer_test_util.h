// Helpers shared by the trainer tests: the tiny config, output folders, logs without wall times.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "train/config.h"

namespace packtree::train::testing {

// A run small enough for a unit test: 8 slots x 8 steps per update, a 16-wide network, 6
// updates, 2 threads; the learning rate decays over updates 2..5.
inline TrainConfig TinyConfig() {
  TrainConfig c;
  c.setting = "pct-s1";
  c.num_envs = 8;
  c.horizon = 8;
  c.epochs = 2;
  c.minibatch = 16;
  c.val_sequences = 8;
  c.val_every = 2;
  c.checkpoint_every = 2;
  c.warm_updates = 2;
  c.dim = 16;
  c.embed_hidden = 16;
  c.ff_hidden = 32;
  c.value_hidden = 32;
  c.steps = 8 * 8 * 6;  // 6 updates
  c.threads = 2;
  c.lr_decay_begin = 8 * 8;
  c.lr_decay_end = 8 * 8 * 5;
  return c;
}

// A fresh folder name under the test temp dir, unique per process.
inline std::string Dir(const std::string& name) {
  return ::testing::TempDir() + "/packtree_train_" + std::to_string(::getpid()) + "_" + name;
}

// The log without the wall-time columns (2 and 3).
inline std::string LogWithoutTimes(const std::string& path) {
  std::ifstream in(path);
  std::string line, out;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string field;
    int k = 0;
    while (std::getline(ss, field, ',')) {
      if (k != 2 && k != 3) out += field + ",";
      ++k;
    }
    out += "\n";
  }
  return out;
}

inline std::string RawBytes(const std::vector<float>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}

}  // namespace packtree::train::testing
