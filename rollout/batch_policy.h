// BatchPolicy: anything that maps the batch (its observation tensors and states) to one
// candidate index per slot. Heuristics and a random policy plug in now; the networks later.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"
#include "core/status.h"
#include "rollout/env_batch.h"

namespace packtree::rollout {

class BatchPolicy {
 public:
  virtual ~BatchPolicy() = default;
  virtual std::string name() const = 0;
  // actions: (B) written for every slot.
  virtual Status Act(const EnvBatch& batch, int32_t* actions) = 0;
};

// Uniform over each slot's candidates, drawn from Rng(EpisodeSeed(seed, episode id), step): the
// choice depends only on the episode and the step, never on threads or slot order.
class RandomBatchPolicy final : public BatchPolicy {
 public:
  explicit RandomBatchPolicy(uint64_t seed) : seed_(seed) {}
  std::string name() const override { return "random"; }
  Status Act(const EnvBatch& batch, int32_t* actions) override;

 private:
  uint64_t seed_;
};

// Runs a core Policy (e.g. a heuristic) on every slot, in parallel, one clone per thread. A
// Decision with an explicit placement is mapped to the candidate with that placement.
class CorePolicyAdapter final : public BatchPolicy {
 public:
  CorePolicyAdapter(std::unique_ptr<Policy> prototype, uint64_t seed);
  ~CorePolicyAdapter() override;
  std::string name() const override;
  Status Act(const EnvBatch& batch, int32_t* actions) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace packtree::rollout
