// Rng: a small, portable, seedable generator (xoshiro256**, seeded by SplitMix64).
// Every random choice in packtree draws from an Rng passed in, seeded from (run seed, stream id),
// so results are identical on every platform and thread count. std:: distributions are not used
// because their output is implementation-defined.
#pragma once

#include <cstdint>

namespace packtree {

inline uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The seed of one episode. Two rules, each pinned by what already depends on its values:
// - EpisodeSeed: episode `episode_id` of a batch run (rollout::EnvBatch: training rollouts and
//   validation; the batch policies); replay files record the run seed and `packtree replay
//   verify` rebuilds every episode from it.
// - TestEpisodeSeed: sequence k of a test set (`packtree eval` and the trainer's closing test
//   table, so every figure in docs/results.md); it seeds that episode's candidate interception.
// Changing either changes recorded results (replay files, the published tables), so both stay;
// every caller uses one of these two, never its own formula.
inline uint64_t EpisodeSeed(uint64_t seed, int64_t episode_id) {
  uint64_t s = seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(episode_id);
  return SplitMix64(s);
}
inline uint64_t TestEpisodeSeed(uint64_t seed, int64_t k) {
  return seed * 1000003ull + static_cast<uint64_t>(k);
}

class Rng {
 public:
  Rng() : Rng(0, 0) {}
  // `stream` separates independent streams of one seed (e.g. the episode id).
  explicit Rng(uint64_t seed, uint64_t stream = 0) { Seed(seed, stream); }

  void Seed(uint64_t seed, uint64_t stream = 0) {
    uint64_t sm = seed ^ (stream * 0xD1B54A32D192ED03ull + 0x8CB92BA72F3D8DD7ull);
    for (auto& w : s_) w = SplitMix64(sm);
  }

  uint64_t NextU64() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift with rejection: unbiased).
  uint64_t Below(uint64_t n) {
    uint64_t x = NextU64();
    __uint128_t m = static_cast<__uint128_t>(x) * n;
    uint64_t low = static_cast<uint64_t>(m);
    if (low < n) {
      const uint64_t threshold = (0 - n) % n;
      while (low < threshold) {
        x = NextU64();
        m = static_cast<__uint128_t>(x) * n;
        low = static_cast<uint64_t>(m);
      }
    }
    return static_cast<uint64_t>(m >> 64);
  }

  // Uniform integer in [lo, hi] (inclusive), lo <= hi.
  int64_t Uniform(int64_t lo, int64_t hi) {
    return lo + static_cast<int64_t>(Below(static_cast<uint64_t>(hi - lo) + 1));
  }

  // Uniform double in [0, 1) with 53 random bits.
  double NextDouble() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }

  // Standard normal (Box-Muller, both draws from this generator).
  double Normal();

  // The raw state, for checkpoints.
  void GetState(uint64_t out[4]) const {
    for (int i = 0; i < 4; ++i) out[i] = s_[i];
  }
  void SetState(const uint64_t in[4]) {
    for (int i = 0; i < 4; ++i) s_[i] = in[i];
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace packtree
