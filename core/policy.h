// Policy: anything that decides where the current item goes. Heuristics (core/heuristics.h) and,
// later, trained networks implement it; `packtree eval` runs any of them the same way.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/geometry.h"
#include "core/random.h"
#include "core/status.h"

namespace packtree {

// Either an index into env.candidates() (candidate >= 0) or an explicit placement of the
// current item (candidate < 0), e.g. from a heuristic that searches its own positions.
struct Decision {
  int32_t candidate = -1;
  Box3 placement;
  // True when the policy's own rule found no placement and this one comes from a fallback (the
  // environment's first-fit candidate, or a fallback phase of the heuristic's generator). The
  // PCT repository's heuristic code ends the episode there; RunEpisode does so on request.
  bool fallback = false;
  // No placement: the policy found none to offer (a proposer under scheme none with no admitted
  // proposal). RunEpisode ends the episode there (Environment::EndWithoutLeaves).
  bool none() const { return candidate < 0 && placement.l == 0; }
};

// The candidate a Decision stands for in `candidates`: its index, or the first candidate whose
// placement is the explicit one. NotFound naming `policy` and the placement when no candidate has
// it (a heuristic that searched its own positions may choose a placement the scheme did not
// generate); OutOfRange for an index beyond the candidates. The one mapping of a Decision to an
// action index for the batch paths (rollout::CorePolicyAdapter, the trainer's warm-start labels).
StatusOr<int32_t> CandidateIndex(const Decision& decision, const CandidateSet& candidates,
                                 const std::string& policy);

class Policy {
 public:
  virtual ~Policy() = default;
  virtual std::string name() const = 0;
  // Called with env.candidates().n > 0. `rng` is this episode's policy stream.
  virtual Decision Decide(const Environment& env, Rng& rng) = 0;
  // An independent copy for another thread.
  virtual std::unique_ptr<Policy> Clone() const = 0;
};

}  // namespace packtree
