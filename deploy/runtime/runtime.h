// The on-robot decision runtime in C++ (docs/deploy_runtime.md); deploy/packtree_deploy.h is the
// same as a plain C API over this class. A Runtime holds one verified bundle and one online
// container episode, and decides exactly as `packtree eval` does with the bundle's checkpoint:
// the episode is core's Environment (ResetOnline, Arrive, apply), the policy model's
// NetworkPolicy (with its diffusion proposer when the bundle has one), the policy stream
// Rng(seed, 1) of core's RunEpisode.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/geometry.h"
#include "core/item_source.h"
#include "core/policy.h"
#include "core/random.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree::deploy {

struct Bundle;  // bundle.h

struct Placement {
  Box3 box;                    // front-left-bottom corner and the sides as placed (grid units)
  int orientation = -1;        // the lowest orientation id giving the sides (-1 in Observe: derive)
  bool from_proposal = false;  // the diffusion proposer's placement was chosen
};

struct BundleInfo {
  std::string path, source, sha256;  // sha256: hex digest of the bundle's HDF5 part
  std::string setting_name, setting_definition;
  int schema_version = 0;
  bool has_proposer = false, proposals = false;
  int golden_episodes = 0;
  int64_t golden_decisions = 0;  // decisions replayed when the bundle was opened
};

class Runtime {
 public:
  // Reads and verifies `bundle_path` (bundle.h's ReadBundle), rebuilds the setting from its keys
  // (refused when its definition differs from the recorded one), the network from its config
  // (refused when the parameter layout differs), and replays every golden episode (refused at
  // the first decision that differs). One line naming the file and the reason on failure. The
  // runtime then has no episode: Reset starts one.
  static StatusOr<std::unique_ptr<Runtime>> Open(const std::string& bundle_path);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  // A new, empty container; `seed` is the episode seed (eval's TestEpisodeSeed(seed, k) for its
  // sequence k). Drops a decision that waits for Observe.
  void Reset(uint64_t seed);
  // The placement of `item` (density <= 0: the setting's items.density), or nullopt when the
  // scheme offers none: the container is full and the episode is over. InvalidArgument for an
  // item the setting cannot take (nothing changes); FailedPrecondition without an episode or
  // while a decision waits for Observe; CapacityExceeded ends the episode.
  StatusOr<std::optional<Placement>> Decide(Item item);
  // The placement actually made for the decided item (see packtree_deploy.h's pt_observe).
  // InvalidArgument, naming the reason, for a placement that fails the scheme's feasibility test
  // or whose orientation id disagrees with its sides (nothing changes, the decision still
  // waits); FailedPrecondition when no decision waits.
  Status Observe(const Placement& made);

  const BundleInfo& info() const { return info_; }
  const Setting& setting() const { return *setting_; }
  // The episode (read-only): the packed boxes, the current item and its candidates.
  const Environment& environment() const { return *env_; }
  bool decision_pending() const { return pending_.has_value(); }

 private:
  Runtime() = default;
  Status ReplayGolden(const Bundle& bundle);

  BundleInfo info_;
  std::unique_ptr<Setting> setting_;  // the Environment keeps a pointer to it
  std::unique_ptr<Environment> env_;
  std::unique_ptr<Policy> policy_;
  Rng rng_;  // the episode's policy stream
  bool running_ = false;
  struct Pending {
    Decision decision;
    Placement placement;
  };
  std::optional<Pending> pending_;
  std::unique_ptr<CandidateSet> check_;  // scratch for the feasibility test of Observe
};

// The lowest orientation id k < orientation_count with Orient(item, k) == placed, or -1.
int OrientationOf(const Size3& item, const Size3& placed, int orientation_count);

}  // namespace packtree::deploy
