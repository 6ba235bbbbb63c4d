// The physics verifier: do the stacks of a packing stand under gravity? It rebuilds one packed
// episode in a Bullet rigid-body world (a container with a floor and four walls), releases the
// boxes one by one in packing order a little above their planned place, lets each settle, and
// measures how far every box moved from its plan. Off the training path: only tools/ and tests
// use it, and it is the only part of packtree that depends on Bullet (docs/physics.md).
//
// Determinism: every episode gets a fresh single-threaded world with a fixed time step, fixed
// solver iterations and bounded settling, so the same input gives bit-identical results on every
// run and in any episode order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/status.h"

namespace packtree::physics {

// Every physical choice of the verifier, in SI units. The defaults are the ones docs/physics.md
// measures with.
struct PhysicsOptions {
  // Real size of the bin's longest side: metres per bin unit = container_m / max(L, W, H). With
  // 1 m a 10-unit bin has 10 cm units and a 100-unit bin 1 cm units (items of 10..50 cm in
  // pct-s1, seed-e1 and the Zhao settings alike).
  double container_m = 1.0;
  // Coulomb friction of every contact (box-box, box-floor, box-wall). Bullet multiplies the two
  // bodies' coefficients, so each body gets sqrt(friction).
  double friction = 0.5;
  double restitution = 0.0;  // of every contact (each body gets sqrt(restitution))
  // Mass per cubic metre of an item of density 1 (the items' `density` column scales it).
  double mass_density_kg_m3 = 200.0;
  // Item densities below this are simulated as this. Bullet's sequential-impulse solver cannot
  // hold a stack whose masses differ several hundredfold (pct-s3 draws densities in (0, 1]: a
  // 0.9 box on a 0.002 one sinks into it and slides off), so the mass ratio stays <= 1 / 0.1.
  double min_density = 0.1;
  // Each box is released this far above its planned resting place, at rest (the arm's release).
  double release_height_m = 0.01;
  // Each box is simulated this much narrower in length and width than planned (half on each
  // side), so that neighbours planned flush do not hold each other up by side friction and a box
  // placed flush with a wall does not start in contact with it. Heights are exact.
  double lateral_clearance_m = 0.002;
  double collision_margin_m = 0.001;  // Bullet's contact margin of the boxes (rounded edges)
  double time_step_s = 1.0 / 240.0;   // one fixed sub-step per step
  int solver_iterations = 50;
  // A world is settled when every box moves slower than these for settle_quiet_steps consecutive
  // steps (and at least min_settle_steps have passed since the last release).
  double quiet_linear_m_s = 0.005;
  double quiet_angular_rad_s = 0.05;
  int settle_quiet_steps = 24;
  int min_settle_steps = 24;
  double max_settle_s = 2.0;    // per box: the settling of one box stops here, settled or not
  double final_settle_s = 2.0;  // after the last box, at most this long again
  // A box has moved when its centre is farther than this from the plan or it turned more.
  double tolerance_m = 0.02;
  double tolerance_deg = 5.0;
  // A release whose box would overlap a box that has moved by more than this is blocked (the arm
  // could not put it there). An overlap with boxes within tolerance (a neighbour that drifted a
  // few millimetres into the clearance) does not block: the box is released and pushes it aside.
  double blocked_depth_m = 0.005;
};

// The first option out of range, or OK.
Status ValidateOptions(const PhysicsOptions& options);

// Where a box ended up, in bin units (the planned centre is (x + l/2, y + w/2, z + h/2)).
struct BoxPose {
  double cx = 0, cy = 0, cz = 0;          // centre
  double qx = 0, qy = 0, qz = 0, qw = 1;  // orientation (unit quaternion)
};

struct BoxOutcome {
  // After the box's own settling (the boxes before it already in place).
  double settled_displacement_m = 0;
  double settled_rotation_deg = 0;
  // After the last box and the final settling of the whole container.
  double final_displacement_m = 0;
  double final_rotation_deg = 0;
  // Largest displacement / rotation seen at any settling point from its release to the end.
  double max_displacement_m = 0;
  double max_rotation_deg = 0;
  int settle_steps = 0;  // steps its own settling took (max_settle_s / time_step_s: did not)
  bool settled = false;  // its own settling reached the quiet criterion
  bool moved = false;    // outside tolerance at some settling point (or blocked)
  // Its planned place was taken at its release (boxes that moved lie there, deeper than
  // blocked_depth_m): it is not released, counts as moved, and its poses stay the plan.
  bool blocked = false;
  BoxPose final_pose;
};

struct EpisodeOutcome {
  bool stands = true;    // no box ever left the tolerance
  int first_moved = -1;  // idx of the first box found outside tolerance (-1: none)
  // idx of the box whose release (and settling) showed that move; == n for the final settling.
  int moved_during = -1;
  int moved_count = 0;              // boxes outside tolerance at some settling point
  int blocked_count = 0;            // releases blocked by fallen boxes (counted in moved_count)
  double worst_displacement_m = 0;  // over every box and settling point
  double worst_rotation_deg = 0;
  int64_t steps = 0;              // simulation steps of the whole episode
  std::vector<BoxOutcome> boxes;  // (n) in packing order
};

// Simulates one packed episode. `placements` are in packing order, in bin units, inside `bin`,
// resting on the floor or on earlier boxes as the packing world placed them (not checked: the
// physics decides); `densities` gives each item's density (size n, > 0), or is empty for 1.
// InvalidArgument for a box outside the bin, two overlapping boxes, a bad density or options out
// of range.
StatusOr<EpisodeOutcome> SimulateEpisode(const Size3& bin, const std::vector<Box3>& placements,
                                         const std::vector<float>& densities,
                                         const PhysicsOptions& options);

}  // namespace packtree::physics
