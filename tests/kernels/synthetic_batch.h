// A synthetic packed policy batch (tests and benchmarks): every state has `items` packed
// items, `candidates` candidate placements and one incoming item, in that node order, with
// random features (per-state streams), positions in [0, 10)^3, and every `mask_every`-th candidate
// masked.
#pragma once

#include <vector>

#include "core/random.h"
#include "kernels/policy.h"

namespace packtree::kernels::testing {

// The reference-size network (64 features) sized for `states` states of up to `nodes` nodes and
// `cands` candidates each, with the attention buffers for training.
inline PolicyConfig SizedPolicyConfig(PolicyEncoder encoder, int states, int nodes, int cands) {
  PolicyConfig c;
  c.encoder = encoder;
  // Synthetic feature sizes (the kernels take any; the trained networks use the observation's,
  // model/observation.h). Kept at the sizes the kernel tests and benchmarks were measured with.
  c.type_features = {9, 8, 3};
  c.max_states = states;
  c.max_nodes_per_state = nodes;
  c.max_rows = states * nodes;
  c.max_candidates = states * cands;
  c.max_pairs = static_cast<int64_t>(states) * nodes * nodes;
  return c;
}

template <typename T>
struct SyntheticBatch {
  std::vector<int> node_offsets, cand_offsets, cand_rows;
  std::vector<uint8_t> mask;
  std::vector<std::vector<T>> features;
  std::vector<std::vector<int>> dst;
  std::vector<T> positions;
  PolicyBatch<T> batch;

  // State b draws from Rng(seed, first_state + b), so a batch of states [s, s + n) has the same
  // contents as those states of a larger batch.
  SyntheticBatch(const PolicyConfig& c, int states, int items, int candidates, uint64_t seed,
                 int mask_every = 5, int first_state = 0) {
    const int types = static_cast<int>(c.type_features.size());
    features.resize(types);
    dst.resize(types);
    node_offsets.push_back(0);
    cand_offsets.push_back(0);
    int row = 0;
    for (int b = 0; b < states; ++b) {
      Rng rng(seed, first_state + b);
      const int counts[3] = {items, candidates, 1};
      for (int k = 0; k < types; ++k) {
        for (int i = 0; i < counts[k % 3]; ++i) {
          if (k == 1) {
            cand_rows.push_back(row);
            mask.push_back(mask_every > 0 && i % mask_every == mask_every - 1 ? 0 : 1);
          }
          dst[k].push_back(row++);
          for (int f = 0; f < c.type_features[k]; ++f) {
            features[k].push_back(static_cast<T>(rng.NextDouble()));
          }
          for (int p = 0; p < 3; ++p) positions.push_back(static_cast<T>(10 * rng.NextDouble()));
        }
      }
      node_offsets.push_back(row);
      cand_offsets.push_back(static_cast<int>(cand_rows.size()));
    }
    batch.num_states = states;
    batch.node_offsets = node_offsets.data();
    for (int k = 0; k < types; ++k) {
      batch.type_rows.push_back(static_cast<int>(dst[k].size()));
      batch.type_features.push_back(features[k].data());
      batch.type_dst.push_back(dst[k].data());
    }
    batch.positions = positions.data();
    batch.cand_offsets = cand_offsets.data();
    batch.cand_rows = cand_rows.data();
    batch.cand_mask = mask.data();
  }
};

}  // namespace packtree::kernels::testing
