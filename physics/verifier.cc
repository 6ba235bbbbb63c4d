// The Bullet world of one episode. Bullet's headers stay in this file: nothing public includes
// them, so users of packtree::physics need no Bullet include path (and BT_USE_DOUBLE_PRECISION,
// which must match the library we link, is set only here).
#include "physics/verifier.h"

#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace packtree::physics {

namespace {

constexpr double kGravity = 9.81;
constexpr double kWallThickness = 0.1;  // metres; thick enough that no box tunnels through
constexpr double kRadToDeg = 57.29577951308232;

Status OptionError(const std::string& field, const std::string& must) {
  return InvalidArgument("physics option " + field + " must be " + must);
}

// A single-threaded Bullet world with its collision configuration, owned together so that the
// bodies are removed before the world goes away.
class World {
 public:
  explicit World(const PhysicsOptions& o)
      : dispatcher_(&config_), world_(&dispatcher_, &broadphase_, &solver_, &config_) {
    world_.setGravity(btVector3(0, 0, -kGravity));
    world_.getSolverInfo().m_numIterations = o.solver_iterations;
  }
  ~World() {
    for (auto it = bodies_.rbegin(); it != bodies_.rend(); ++it) world_.removeRigidBody(it->get());
  }
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // A box of the given half extents centred at `centre`; mass 0 makes it static.
  btRigidBody* AddBox(const btVector3& half, const btVector3& centre, double mass, double friction,
                      double restitution, double margin) {
    auto shape = std::make_unique<btBoxShape>(half);
    shape->setMargin(static_cast<btScalar>(margin));
    btVector3 inertia(0, 0, 0);
    if (mass > 0) shape->calculateLocalInertia(static_cast<btScalar>(mass), inertia);
    btRigidBody::btRigidBodyConstructionInfo info(static_cast<btScalar>(mass), nullptr, shape.get(),
                                                  inertia);
    info.m_startWorldTransform.setIdentity();
    info.m_startWorldTransform.setOrigin(centre);
    info.m_friction = static_cast<btScalar>(friction);
    info.m_restitution = static_cast<btScalar>(restitution);
    auto body = std::make_unique<btRigidBody>(info);
    shapes_.push_back(std::move(shape));
    bodies_.push_back(std::move(body));
    btRigidBody* added = bodies_.back().get();
    world_.addRigidBody(added);
    return added;
  }

  // The deepest overlap (metres, >= 0) a box of these half extents at `centre` would have with
  // the boxes in the world that have moved (boxes[user index].moved; the container's user index
  // is -1), before it is added.
  double OverlapDepth(const btVector3& half, const btVector3& centre, double margin,
                      const std::vector<BoxOutcome>& boxes) {
    btBoxShape shape(half);
    shape.setMargin(static_cast<btScalar>(margin));
    btCollisionObject probe;
    probe.setCollisionShape(&shape);
    btTransform tr;
    tr.setIdentity();
    tr.setOrigin(centre);
    probe.setWorldTransform(tr);
    struct Deepest : btCollisionWorld::ContactResultCallback {
      explicit Deepest(const std::vector<BoxOutcome>& b) : boxes(b) {}
      const std::vector<BoxOutcome>& boxes;
      double depth = 0;
      bool Moved(const btCollisionObjectWrapper* w) const {
        const int i = w->getCollisionObject()->getUserIndex();
        return i >= 0 && boxes[i].moved;
      }
      btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper* a, int, int,
                               const btCollisionObjectWrapper* b, int, int) override {
        if (Moved(a) || Moved(b)) depth = std::max(depth, -static_cast<double>(cp.getDistance()));
        return 0;
      }
    } deepest(boxes);
    world_.contactTest(&probe, deepest);
    return deepest.depth;
  }

  // One fixed step (maxSubSteps = 0: exactly one internal step of `dt`, no interpolation).
  void Step(double dt) { world_.stepSimulation(static_cast<btScalar>(dt), 0); }

 private:
  btDefaultCollisionConfiguration config_;
  btCollisionDispatcher dispatcher_;
  btDbvtBroadphase broadphase_;
  btSequentialImpulseConstraintSolver solver_;
  btDiscreteDynamicsWorld world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btRigidBody>> bodies_;
};

struct SettleResult {
  int steps = 0;
  bool settled = false;
};

// Steps until every box is quiet for settle_quiet_steps consecutive steps (after at least
// min_steps), or max_steps.
SettleResult Settle(World& world, const std::vector<btRigidBody*>& boxes, const PhysicsOptions& o,
                    int max_steps) {
  SettleResult r;
  int quiet = 0;
  while (r.steps < max_steps) {
    world.Step(o.time_step_s);
    ++r.steps;
    bool all_quiet = true;
    for (const btRigidBody* b : boxes) {
      if (b == nullptr) continue;  // blocked
      if (b->getLinearVelocity().length() >= o.quiet_linear_m_s ||
          b->getAngularVelocity().length() >= o.quiet_angular_rad_s) {
        all_quiet = false;
        break;
      }
    }
    quiet = all_quiet ? quiet + 1 : 0;
    if (r.steps >= o.min_settle_steps && quiet >= o.settle_quiet_steps) {
      r.settled = true;
      break;
    }
  }
  return r;
}

int StepsFor(double seconds, double dt) {
  return std::max(1, static_cast<int>(std::lround(seconds / dt)));
}

}  // namespace

Status ValidateOptions(const PhysicsOptions& o) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!positive(o.container_m)) return OptionError("container_m", "> 0");
  if (!non_negative(o.friction) || o.friction > 10) return OptionError("friction", "in [0, 10]");
  if (!non_negative(o.restitution) || o.restitution > 1)
    return OptionError("restitution", "in [0, 1]");
  if (!positive(o.mass_density_kg_m3)) return OptionError("mass_density_kg_m3", "> 0");
  if (!non_negative(o.min_density)) return OptionError("min_density", ">= 0");
  if (!non_negative(o.release_height_m)) return OptionError("release_height_m", ">= 0");
  if (!non_negative(o.lateral_clearance_m)) return OptionError("lateral_clearance_m", ">= 0");
  if (!positive(o.collision_margin_m)) return OptionError("collision_margin_m", "> 0");
  if (!positive(o.time_step_s) || o.time_step_s > 0.1)
    return OptionError("time_step_s", "in (0, 0.1]");
  if (o.solver_iterations < 1 || o.solver_iterations > 10000)
    return OptionError("solver_iterations", "in [1, 10000]");
  if (!positive(o.quiet_linear_m_s)) return OptionError("quiet_linear_m_s", "> 0");
  if (!positive(o.quiet_angular_rad_s)) return OptionError("quiet_angular_rad_s", "> 0");
  if (o.settle_quiet_steps < 1) return OptionError("settle_quiet_steps", ">= 1");
  if (o.min_settle_steps < 0) return OptionError("min_settle_steps", ">= 0");
  if (!positive(o.max_settle_s)) return OptionError("max_settle_s", "> 0");
  if (!non_negative(o.final_settle_s)) return OptionError("final_settle_s", ">= 0");
  if (!positive(o.tolerance_m)) return OptionError("tolerance_m", "> 0");
  if (!positive(o.tolerance_deg)) return OptionError("tolerance_deg", "> 0");
  if (!positive(o.blocked_depth_m)) return OptionError("blocked_depth_m", "> 0");
  return Status::Ok();
}

StatusOr<EpisodeOutcome> SimulateEpisode(const Size3& bin, const std::vector<Box3>& placements,
                                         const std::vector<float>& densities,
                                         const PhysicsOptions& o) {
  if (Status st = ValidateOptions(o); !st.ok()) return st;
  const size_t n = placements.size();
  if (!densities.empty() && densities.size() != n)
    return InvalidArgument("physics: " + std::to_string(densities.size()) + " densities for " +
                           std::to_string(n) + " boxes");
  const double scale = o.container_m / std::max({bin.l, bin.w, bin.h});  // metres per unit
  for (size_t i = 0; i < n; ++i) {
    const Box3& b = placements[i];
    if (b.l <= 0 || b.w <= 0 || b.h <= 0 || !InsideBin(b, bin))
      return InvalidArgument("physics: box " + std::to_string(i) + " lies outside the bin");
    if (std::min(b.l, b.w) * scale <= o.lateral_clearance_m + 2 * o.collision_margin_m)
      return InvalidArgument("physics: box " + std::to_string(i) +
                             " is narrower than lateral_clearance_m + 2 collision_margin_m");
    for (size_t j = 0; j < i; ++j)
      if (BoxesOverlap(placements[j], b))
        return InvalidArgument("physics: boxes " + std::to_string(j) + " and " + std::to_string(i) +
                               " overlap in the plan");
    if (!densities.empty() && !(densities[i] > 0 && std::isfinite(densities[i])))
      return InvalidArgument("physics: box " + std::to_string(i) + " has density " +
                             std::to_string(densities[i]) + " (must be > 0)");
  }

  World world(o);
  const double friction = std::sqrt(o.friction);  // Bullet's pair friction is the product
  const double restitution = std::sqrt(o.restitution);
  // The container: a floor and four walls, static, flush with the bin's faces.
  const double bl = bin.l * scale, bw = bin.w * scale;
  const double wall_h = bin.h * scale + o.release_height_m + 0.5;
  const double t = kWallThickness;
  world.AddBox(btVector3(bl / 2 + t, bw / 2 + t, t / 2), btVector3(bl / 2, bw / 2, -t / 2), 0,
               friction, restitution, o.collision_margin_m);
  world.AddBox(btVector3(t / 2, bw / 2 + t, wall_h / 2), btVector3(-t / 2, bw / 2, wall_h / 2), 0,
               friction, restitution, o.collision_margin_m);
  world.AddBox(btVector3(t / 2, bw / 2 + t, wall_h / 2), btVector3(bl + t / 2, bw / 2, wall_h / 2),
               0, friction, restitution, o.collision_margin_m);
  world.AddBox(btVector3(bl / 2 + t, t / 2, wall_h / 2), btVector3(bl / 2, -t / 2, wall_h / 2), 0,
               friction, restitution, o.collision_margin_m);
  world.AddBox(btVector3(bl / 2 + t, t / 2, wall_h / 2), btVector3(bl / 2, bw + t / 2, wall_h / 2),
               0, friction, restitution, o.collision_margin_m);

  EpisodeOutcome out;
  out.boxes.resize(n);
  std::vector<btRigidBody*> bodies;
  std::vector<btVector3> planned;  // planned centres in metres
  bodies.reserve(n);
  planned.reserve(n);
  const int max_steps = StepsFor(o.max_settle_s, o.time_step_s);

  // Measures box j against its plan; marks it moved (and the episode's first move) when outside
  // tolerance. `during` is the idx of the release being settled (n: the final settling).
  auto mark_moved = [&](size_t j, int during) {
    BoxOutcome& box = out.boxes[j];
    if (box.moved) return;
    box.moved = true;
    ++out.moved_count;
    if (out.first_moved < 0) {
      out.first_moved = static_cast<int>(j);
      out.moved_during = during;
    }
  };
  auto measure = [&](size_t j, int during, double* displacement, double* rotation) {
    if (bodies[j] == nullptr) return;  // blocked: never released, its numbers stay 0
    const btTransform& tr = bodies[j]->getWorldTransform();
    *displacement = static_cast<double>((tr.getOrigin() - planned[j]).length());
    const double w = std::min(1.0, std::fabs(static_cast<double>(tr.getRotation().getW())));
    *rotation = 2.0 * std::acos(w) * kRadToDeg;
    BoxOutcome& box = out.boxes[j];
    box.max_displacement_m = std::max(box.max_displacement_m, *displacement);
    box.max_rotation_deg = std::max(box.max_rotation_deg, *rotation);
    out.worst_displacement_m = std::max(out.worst_displacement_m, *displacement);
    out.worst_rotation_deg = std::max(out.worst_rotation_deg, *rotation);
    if (*displacement > o.tolerance_m || *rotation > o.tolerance_deg) mark_moved(j, during);
  };

  for (size_t i = 0; i < n; ++i) {
    const Box3& b = placements[i];
    const double lx = b.l * scale, wy = b.w * scale, hz = b.h * scale;
    const btVector3 centre((b.x + b.l / 2.0) * scale, (b.y + b.w / 2.0) * scale,
                           (b.z + b.h / 2.0) * scale);
    const double density = std::max(o.min_density, densities.empty() ? 1.0 : densities[i]);
    const double mass = density * o.mass_density_kg_m3 * lx * wy * hz;
    const btVector3 half((lx - o.lateral_clearance_m) / 2, (wy - o.lateral_clearance_m) / 2,
                         hz / 2);
    planned.push_back(centre);
    const btVector3 release = centre + btVector3(0, 0, o.release_height_m);
    BoxOutcome& box = out.boxes[i];
    if (world.OverlapDepth(half, release, o.collision_margin_m, out.boxes) > o.blocked_depth_m) {
      bodies.push_back(nullptr);
      box.blocked = true;
      box.final_pose = {centre.x() / scale, centre.y() / scale, centre.z() / scale, 0, 0, 0, 1};
      ++out.blocked_count;
      mark_moved(i, static_cast<int>(i));
      continue;
    }
    bodies.push_back(
        world.AddBox(half, release, mass, friction, restitution, o.collision_margin_m));
    bodies.back()->setUserIndex(static_cast<int>(i));  // OverlapDepth finds its outcome
    const SettleResult s = Settle(world, bodies, o, max_steps);
    out.steps += s.steps;
    box.settle_steps = s.steps;
    box.settled = s.settled;
    // Every earlier box it may have disturbed, in packing order (so the first move reported is
    // the lowest idx that moved), then the new box itself.
    for (size_t j = 0; j < i; ++j) {
      double d, r;
      measure(j, static_cast<int>(i), &d, &r);
    }
    measure(i, static_cast<int>(i), &box.settled_displacement_m, &box.settled_rotation_deg);
  }
  if (n > 0 && o.final_settle_s > 0)
    out.steps += Settle(world, bodies, o, StepsFor(o.final_settle_s, o.time_step_s)).steps;
  for (size_t j = 0; j < n; ++j) {
    BoxOutcome& box = out.boxes[j];
    measure(j, static_cast<int>(n), &box.final_displacement_m, &box.final_rotation_deg);
    if (bodies[j] == nullptr) continue;
    const btTransform& tr = bodies[j]->getWorldTransform();
    const btQuaternion q = tr.getRotation();
    box.final_pose = {tr.getOrigin().x() / scale,
                      tr.getOrigin().y() / scale,
                      tr.getOrigin().z() / scale,
                      q.x(),
                      q.y(),
                      q.z(),
                      q.w()};
  }
  out.stands = out.moved_count == 0;
  return out;
}

}  // namespace packtree::physics
