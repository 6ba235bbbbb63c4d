// packtree.EnvBatch (rollout::EnvBatch in its own oneTBB arena, observations as zero-copy NumPy
// views) and packtree.load_policy (a checkpoint's network acting greedily on an observation).
#include <oneapi/tbb/task_arena.h>
#include <pybind11/stl.h>

#include <atomic>
#include <memory>

#include "core/item_source.h"
#include "model/checkpoint.h"
#include "model/network_policy.h"
#include "model/policy_model.h"
#include "python/module.h"
#include "rollout/env_batch.h"

namespace packtree::python {

namespace {

// The engine of one Python EnvBatch. Every NumPy view of its buffers holds a reference to it
// (a capsule owning a shared_ptr), so a view stays valid memory after close() or after the
// EnvBatch object is gone; its content is what the engine last wrote there.
struct Engine {
  Engine(const Setting& setting, const rollout::EnvBatchOptions& options, int threads)
      : batch(setting, options),
        arena(threads > 0 ? threads : tbb::task_arena::automatic),
        actions(options.batch_size),
        items(options.batch_size) {}
  rollout::EnvBatch batch;
  tbb::task_arena arena;
  std::vector<int32_t> actions;  // (B) the validated actions of the step in flight
  std::vector<Item> items;       // (B) the validated items of the arrival in flight (online)
};

// The keys of an observation dict and the engine buffer each one views (docs/python.md).
py::dict ObservationViews(const model::BatchObservation& o, py::handle owner) {
  const py::ssize_t b = o.num_states, nb = o.num_boxes, nc = o.num_candidates, nn = o.num_nodes;
  py::dict d;
  d["node_offsets"] = View(o.node_offsets.data(), {b + 1}, owner);
  d["box_offsets"] = View(o.box_offsets.data(), {b + 1}, owner);
  d["cand_offsets"] = View(o.cand_offsets.data(), {b + 1}, owner);
  d["box_features"] = View(o.box_features.data(), {nb, model::kBoxFeatures}, owner);
  d["box_node"] = View(o.box_node.data(), {nb}, owner);
  d["cand_features"] = View(o.cand_features.data(), {nc, o.cand_dim}, owner);
  d["cand_node"] = View(o.cand_node.data(), {nc}, owner);
  d["cand_source"] = View(o.cand_source.data(), {nc}, owner);
  d["item_features"] = View(o.item_features.data(), {b, model::kItemFeatures}, owner);
  d["item_node"] = View(o.item_node.data(), {b}, owner);
  d["positions"] = View(o.positions.data(), {nn, 3}, owner);
  return d;
}

py::dict FinishedArrays(const std::vector<rollout::EpisodeStats>& f) {
  const auto n = static_cast<py::ssize_t>(f.size());
  py::array_t<int64_t> id(n);
  py::array_t<double> uti(n), ret(n);
  py::array_t<int32_t> packed(n);
  for (py::ssize_t k = 0; k < n; ++k) {
    id.mutable_at(k) = f[k].episode_id;
    uti.mutable_at(k) = f[k].utilization;
    packed.mutable_at(k) = f[k].num_packed;
    ret.mutable_at(k) = f[k].episode_return;
  }
  py::dict d;
  d["episode_id"] = id;
  d["utilization"] = uti;
  d["num_packed"] = packed;
  d["episode_return"] = ret;
  return d;
}

class PyEnvBatch {
 public:
  PyEnvBatch(const PySetting& setting, int32_t num_envs, uint64_t seed, int threads, bool online)
      : setting_(setting), threads_(threads) {
    if (num_envs <= 0)
      ThrowInvalidArgument("num_envs must be positive, not " + std::to_string(num_envs));
    if (threads < 0)
      ThrowInvalidArgument("threads must be >= 0 (0: all cores), not " + std::to_string(threads));
    rollout::EnvBatchOptions options;
    options.batch_size = num_envs;
    options.seed = seed;
    options.online = online;
    engine_ = std::make_shared<Engine>(setting_.setting, options, threads);
  }

  py::object Reset() {
    // A reference of our own: close() from another thread while this steps frees nothing.
    const std::shared_ptr<Engine> keep = Live("reset");
    Engine& e = *keep;
    Status st;
    {
      Busy busy(this);
      py::gil_scoped_release release;
      st = e.arena.execute([&] { return e.batch.Reset(); });
    }
    ThrowIfError(st);
    reset_ = true;
    if (e.batch.options().online) return py::none();  // every slot awaits its first item
    return ObservationViews(e.batch.observation(), Owner(keep));
  }

  py::tuple Step(const py::array& actions) {
    const std::shared_ptr<Engine> keep = Live("step");
    Engine& e = *keep;
    if (!reset_) ThrowStatus(FailedPrecondition("EnvBatch.step before reset()"));
    CheckActions(actions, e);
    Status st;
    {
      Busy busy(this);
      py::gil_scoped_release release;
      st = e.arena.execute([&] { return e.batch.Step(e.actions.data()); });
    }
    ThrowIfError(st);
    const py::ssize_t b = e.batch.size();
    py::capsule owner = Owner(keep);
    // Online, every slot awaits its next item now: the observation comes after arrive().
    const py::object observation = e.batch.options().online
                                       ? py::object(py::none())
                                       : py::object(ObservationViews(e.batch.observation(), owner));
    return py::make_tuple(observation, View(e.batch.rewards(), {b}, owner),
                          ReadOnly(py::array(py::dtype("bool"), std::vector<py::ssize_t>{b},
                                             std::vector<py::ssize_t>{}, e.batch.dones(), owner)),
                          FinishedArrays(e.batch.TakeFinished()));
  }

  // Online batches: the next item of every slot awaiting one (the other rows are ignored).
  // items: (B, 3) sides, or (B, 4) sides and density. Returns (awaiting, dones, finished):
  // a slot whose item had no candidate ended its episode (dones), was reset and awaits again;
  // call arrive until no slot awaits, then observation().
  py::tuple Arrive(const py::array& items) {
    const std::shared_ptr<Engine> keep = Live("arrive");
    Engine& e = *keep;
    if (!e.batch.options().online)
      ThrowStatus(FailedPrecondition(
          "EnvBatch.arrive on a generated batch (EnvBatch(..., online=True) takes items)"));
    if (!reset_) ThrowStatus(FailedPrecondition("EnvBatch.arrive before reset()"));
    CheckItems(items, e);
    Status st;
    {
      Busy busy(this);
      py::gil_scoped_release release;
      st = e.arena.execute([&] { return e.batch.Arrive(e.items.data()); });
    }
    ThrowIfError(st);
    const py::ssize_t b = e.batch.size();
    py::array_t<bool> awaiting(b);
    for (int32_t s = 0; s < e.batch.size(); ++s) awaiting.mutable_at(s) = e.batch.awaiting_item(s);
    return py::make_tuple(
        awaiting,
        ReadOnly(py::array(py::dtype("bool"), std::vector<py::ssize_t>{b},
                           std::vector<py::ssize_t>{}, e.batch.dones(), Owner(keep))),
        FinishedArrays(e.batch.TakeFinished()));
  }

  py::dict Observation() {
    const std::shared_ptr<Engine> keep = Live("observation");
    if (keep->batch.num_awaiting() > 0)
      ThrowStatus(FailedPrecondition(std::to_string(keep->batch.num_awaiting()) +
                                     " slots await an item: call arrive() first"));
    return ObservationViews(keep->batch.observation(), Owner(keep));
  }

  void Close() { engine_.reset(); }
  bool closed() const { return engine_ == nullptr; }
  int32_t size() { return Live("num_envs")->batch.size(); }
  py::array_t<int64_t> EpisodeIds() {
    Engine& e = *Live("episode_ids");
    py::array_t<int64_t> ids(e.batch.size());
    for (int32_t b = 0; b < e.batch.size(); ++b) ids.mutable_at(b) = e.batch.episode_id(b);
    return ids;
  }
  int64_t total_steps() { return Live("total_steps")->batch.total_steps(); }
  const PySetting& setting() const { return setting_; }
  int threads() const { return threads_; }
  uint64_t seed() { return Live("seed")->batch.options().seed; }
  // The address of a named engine buffer, for the zero-copy test.
  uintptr_t BufferAddress(const std::string& name) {
    const rollout::EnvBatch& b = Live("buffer address")->batch;
    const model::BatchObservation& o = b.observation();
    if (name == "box_features") return reinterpret_cast<uintptr_t>(o.box_features.data());
    if (name == "cand_features") return reinterpret_cast<uintptr_t>(o.cand_features.data());
    if (name == "cand_offsets") return reinterpret_cast<uintptr_t>(o.cand_offsets.data());
    if (name == "item_features") return reinterpret_cast<uintptr_t>(o.item_features.data());
    if (name == "rewards") return reinterpret_cast<uintptr_t>(b.rewards());
    if (name == "dones") return reinterpret_cast<uintptr_t>(b.dones());
    ThrowInvalidArgument("no engine buffer named '" + name + "'");
  }

 private:
  // Marks the batch as stepping: a second Python thread stepping the same batch raises
  // instead of racing (the GIL is released while it steps).
  struct Busy {
    explicit Busy(PyEnvBatch* env) : env_(env) {
      if (env_->busy_.exchange(true))
        ThrowStatus(FailedPrecondition("EnvBatch is being stepped by another thread"));
    }
    ~Busy() { env_->busy_ = false; }
    PyEnvBatch* env_;
  };

  const std::shared_ptr<Engine>& Live(const char* what) const {
    if (!engine_)
      ThrowStatus(FailedPrecondition(std::string("EnvBatch.") + what + " after close()"));
    return engine_;
  }
  // The base object of the views: a reference to the engine, dropped with the last view.
  static py::capsule Owner(const std::shared_ptr<Engine>& engine) {
    return py::capsule(new std::shared_ptr<Engine>(engine),
                       [](void* p) { delete static_cast<std::shared_ptr<Engine>*>(p); });
  }

  // actions: (B) integers, 0 <= actions[b] < the number of candidates of slot b. Nothing steps
  // when one is wrong.
  void CheckActions(const py::array& actions, Engine& e) const {
    const int32_t n = e.batch.size();
    if (actions.ndim() != 1 || actions.shape(0) != n)
      ThrowInvalidArgument("actions must have shape (" + std::to_string(n) + ",), not " +
                           py::str(py::tuple(actions.attr("shape"))).cast<std::string>());
    const char kind = actions.dtype().kind();
    if (kind != 'i' && kind != 'u')
      ThrowInvalidArgument("actions must be integers, not " +
                           py::str(actions.dtype()).cast<std::string>());
    auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(actions);
    const int64_t* v = a.data();
    for (int32_t b = 0; b < n; ++b) {
      if (e.batch.awaiting_item(b))
        ThrowStatus(FailedPrecondition("slot " + std::to_string(b) +
                                       " awaits an item: call arrive() until no slot awaits"));
      const int32_t count = e.batch.env(b).candidates().n;
      if (v[b] < 0 || v[b] >= count)
        ThrowStatus(OutOfRange("actions[" + std::to_string(b) + "] = " + std::to_string(v[b]) +
                               " is outside slot " + std::to_string(b) + "'s " +
                               std::to_string(count) + " candidates"));
      e.actions[b] = static_cast<int32_t>(v[b]);
    }
  }

  // items: (B, 3) or (B, 4); the rows of awaiting slots must be items the setting can place
  // (checked here, so that a bad item raises before any slot moves).
  void CheckItems(const py::array& items, Engine& e) const {
    const int32_t n = e.batch.size();
    if (items.ndim() != 2 || items.shape(0) != n || (items.shape(1) != 3 && items.shape(1) != 4))
      ThrowInvalidArgument("items must have shape (" + std::to_string(n) + ", 3) (sides) or (" +
                           std::to_string(n) + ", 4) (sides, density), not " +
                           py::str(py::tuple(items.attr("shape"))).cast<std::string>());
    const py::ssize_t cols = items.shape(1);
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(items);
    for (int32_t b = 0; b < n; ++b) {
      if (!e.batch.awaiting_item(b)) continue;
      const double* row = a.data() + b * cols;
      for (int k = 0; k < 3; ++k)
        if (!(row[k] >= 1 && row[k] <= 1e9 && row[k] == static_cast<int64_t>(row[k])))
          ThrowInvalidArgument("items[" + std::to_string(b) +
                               "]: the sides must be positive integers");
      Item item{{static_cast<int32_t>(row[0]), static_cast<int32_t>(row[1]),
                 static_cast<int32_t>(row[2])},
                cols == 4 ? static_cast<float>(row[3]) : 1.0f};
      Status st = ValidateSequenceForSetting(setting_.setting, {item}, -1);
      if (!st.ok()) ThrowInvalidArgument("items[" + std::to_string(b) + "]: " + st.message());
      e.items[b] = item;
    }
  }

  PySetting setting_;
  int threads_;
  std::shared_ptr<Engine> engine_;
  std::atomic<bool> busy_{false};
  bool reset_ = false;
};

// A checkpoint's network acting greedily on batch observations (the first pass of
// model::NetworkPolicy: the observation's candidates only, no proposals).
class PyPolicy {
 public:
  PyPolicy(const std::string& path, const py::object& setting) : path_(path) {
    model::Checkpoint ckpt = ValueOrThrow(model::LoadCheckpoint(path));
    model::ModelConfig config = ValueOrThrow(model::ModelConfig::FromJson(ckpt.config_json, path));
    if (setting.is_none()) {
      setting_ = {config.setting, config.setting_overrides, ValueOrThrow(config.ResolveSetting())};
    } else {
      setting_ = setting.cast<PySetting>();
    }
    // LoadNetworkPolicy's checks (the spec, the parameter count) and notes.
    (void)ValueOrThrow(model::LoadNetworkPolicy(path, setting_.setting, &notes_));
    spec_ = ValueOrThrow(model::ModelSpec::FromConfig(config));
    params_ = std::move(ckpt.params);
  }

  // log_probs (num_candidates) and values (num_states) of an observation dict.
  py::tuple Forward(const py::dict& observation) {
    Load(observation);
    py::array_t<float> log_probs(std::max(obs_.num_candidates, 1)), values(obs_.num_states);
    float* lp = log_probs.mutable_data();
    float* v = values.mutable_data();
    // With the GIL held: the model's buffers and obs_ are this object's, one caller at a time.
    model_->Forward(params_.data(), obs_, lp, v, false);
    log_probs.resize({obs_.num_candidates});
    return py::make_tuple(log_probs, values);
  }

  // The greedy candidate of every state (-1 for a state without candidates).
  py::array_t<int32_t> Act(const py::dict& observation) {
    py::tuple out = Forward(observation);
    const auto lp = out[0].cast<py::array_t<float>>();
    py::array_t<int32_t> actions(obs_.num_states);
    for (int32_t b = 0; b < obs_.num_states; ++b) {
      const int32_t c0 = obs_.cand_offsets[b], n = obs_.cand_offsets[b + 1] - c0;
      actions.mutable_at(b) = n > 0 ? model::GreedyCandidate(lp.data() + c0, n) : -1;
    }
    return actions;
  }

  const std::string& path() const { return path_; }
  const PySetting& setting() const { return setting_; }
  const std::vector<std::string>& notes() const { return notes_; }

 private:
  template <typename T>
  static void Take(const py::dict& d, const char* key, py::ssize_t rows, py::ssize_t cols,
                   std::vector<T>* out) {
    if (!d.contains(key)) ThrowInvalidArgument(std::string("observation has no '") + key + "'");
    auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(d[key]);
    if (!a) ThrowInvalidArgument(std::string("observation['") + key + "'] is not an array");
    const bool shape_ok = cols == 0 ? (a.ndim() == 1 && a.shape(0) == rows)
                                    : (a.ndim() == 2 && a.shape(0) == rows && a.shape(1) == cols);
    if (!shape_ok)
      ThrowInvalidArgument(std::string("observation['") + key + "'] has shape " +
                           py::str(py::tuple(a.attr("shape"))).cast<std::string>() +
                           ", expected (" + std::to_string(rows) +
                           (cols ? ", " + std::to_string(cols) : std::string(",")) + ")");
    out->assign(a.data(), a.data() + a.size());
  }

  static void CheckOffsets(const std::vector<int32_t>& off, int32_t total, const char* key) {
    if (off.front() != 0 || off.back() != total)
      ThrowInvalidArgument(std::string("observation['") + key + "'] must run from 0 to " +
                           std::to_string(total));
    for (size_t k = 1; k < off.size(); ++k)
      if (off[k] < off[k - 1])
        ThrowInvalidArgument(std::string("observation['") + key + "'] decreases at " +
                             std::to_string(k));
  }

  static void CheckNodes(const std::vector<int32_t>& nodes, int32_t num_nodes, const char* key) {
    for (size_t k = 0; k < nodes.size(); ++k)
      if (nodes[k] < 0 || nodes[k] >= num_nodes)
        ThrowInvalidArgument(std::string("observation['") + key + "'][" + std::to_string(k) +
                             "] = " + std::to_string(nodes[k]) + " is not a node row");
  }

  // Copies an observation dict into obs_ (checked, so the network never reads outside it).
  void Load(const py::dict& d) {
    if (!d.contains("node_offsets")) ThrowInvalidArgument("observation has no 'node_offsets'");
    const py::ssize_t b = py::len(d["node_offsets"]) - 1;
    if (b < 1) ThrowInvalidArgument("observation['node_offsets'] needs at least 2 entries");
    Take(d, "node_offsets", b + 1, 0, &obs_.node_offsets);
    Take(d, "box_offsets", b + 1, 0, &obs_.box_offsets);
    Take(d, "cand_offsets", b + 1, 0, &obs_.cand_offsets);
    const int32_t nb = obs_.box_offsets.back(), nc = obs_.cand_offsets.back(),
                  nn = obs_.node_offsets.back();
    const py::ssize_t cand_dim =
        d.contains("cand_features") && py::array(d["cand_features"]).ndim() == 2
            ? py::array(d["cand_features"]).shape(1)
            : 0;
    if (cand_dim != spec_.cand_features)
      ThrowInvalidArgument("observation['cand_features'] needs " +
                           std::to_string(spec_.cand_features) + " columns for " + path_);
    Take(d, "box_features", nb, model::kBoxFeatures, &obs_.box_features);
    Take(d, "box_node", nb, 0, &obs_.box_node);
    Take(d, "cand_features", nc, cand_dim, &obs_.cand_features);
    Take(d, "cand_node", nc, 0, &obs_.cand_node);
    Take(d, "item_features", b, model::kItemFeatures, &obs_.item_features);
    Take(d, "item_node", b, 0, &obs_.item_node);
    Take(d, "positions", nn, 3, &obs_.positions);
    obs_.cand_source.assign(nc, 0);
    if (d.contains("cand_source")) Take(d, "cand_source", nc, 0, &obs_.cand_source);
    CheckOffsets(obs_.box_offsets, nb, "box_offsets");
    CheckOffsets(obs_.cand_offsets, nc, "cand_offsets");
    CheckOffsets(obs_.node_offsets, nn, "node_offsets");
    for (py::ssize_t s = 0; s < b; ++s) {
      const int32_t nodes = obs_.node_offsets[s + 1] - obs_.node_offsets[s];
      const int32_t parts = obs_.box_offsets[s + 1] - obs_.box_offsets[s] +
                            obs_.cand_offsets[s + 1] - obs_.cand_offsets[s] + 1;
      if (nodes != parts)
        ThrowInvalidArgument("observation state " + std::to_string(s) + " has " +
                             std::to_string(nodes) + " nodes, not boxes + candidates + 1");
      // The network's buffers are sized by the policy's setting (PolicyModel).
      const Capacities& cap = setting_.setting.capacity;
      const int32_t boxes = obs_.box_offsets[s + 1] - obs_.box_offsets[s];
      const int32_t cands = obs_.cand_offsets[s + 1] - obs_.cand_offsets[s];
      if (boxes > cap.max_items || cands > cap.max_leaves())
        ThrowInvalidArgument("observation state " + std::to_string(s) + " has " +
                             std::to_string(boxes) + " boxes and " + std::to_string(cands) +
                             " candidates, over the policy's setting (capacity.max_items=" +
                             std::to_string(cap.max_items) + ", " +
                             std::to_string(cap.max_leaves()) +
                             " candidates): load_policy(path, setting) with the observation's");
    }
    CheckNodes(obs_.box_node, nn, "box_node");
    CheckNodes(obs_.cand_node, nn, "cand_node");
    CheckNodes(obs_.item_node, nn, "item_node");
    obs_.num_states = static_cast<int32_t>(b);
    obs_.num_boxes = nb;
    obs_.num_candidates = nc;
    obs_.num_nodes = nn;
    obs_.cand_dim = static_cast<int32_t>(cand_dim);
    if (!model_ || model_->max_states() < obs_.num_states)
      model_ =
          std::make_unique<model::PolicyModel>(spec_, setting_.setting, obs_.num_states, false);
  }

  std::string path_;
  PySetting setting_;
  std::vector<std::string> notes_;
  model::ModelSpec spec_;
  std::vector<float> params_;
  std::unique_ptr<model::PolicyModel> model_;
  model::BatchObservation obs_;
};

}  // namespace

void BindEnv(py::module_& m) {
  py::class_<PyEnvBatch>(m, "EnvBatch",
                         "num_envs episodes of one Setting stepped together in C++ on `threads` "
                         "worker threads (0: all cores), with auto-reset (docs/python.md).")
      .def(py::init<const PySetting&, int32_t, uint64_t, int, bool>(), py::arg("setting"),
           py::arg("num_envs"), py::arg("seed") = 1, py::arg("threads") = 0, py::kw_only(),
           py::arg("online") = false,
           "online: the caller gives every slot's items (arrive) instead of the setting's "
           "generated sequences.")
      .def("reset", &PyEnvBatch::Reset,
           "Starts episodes 0 .. num_envs-1; returns the observation (views).")
      .def("step", &PyEnvBatch::Step, py::arg("actions"),
           "actions: (num_envs) candidate indices. Returns (observation, rewards, dones, "
           "finished); observation, rewards and dones are read-only views on the engine's "
           "buffers, valid until the next step or reset.")
      .def("arrive", &PyEnvBatch::Arrive, py::arg("items"),
           "Online batches: items (num_envs, 3 or 4) for the slots awaiting one. Returns "
           "(awaiting, dones, finished); call until no slot awaits, then observation().")
      .def("observation", &PyEnvBatch::Observation, "The current observation (views).")
      .def("close", &PyEnvBatch::Close)
      .def_property_readonly("closed", &PyEnvBatch::closed)
      .def_property_readonly("num_envs", &PyEnvBatch::size)
      .def_property_readonly("setting", &PyEnvBatch::setting)
      .def_property_readonly("threads", &PyEnvBatch::threads)
      .def_property_readonly("seed", &PyEnvBatch::seed)
      .def_property_readonly("total_steps", &PyEnvBatch::total_steps)
      .def("episode_ids", &PyEnvBatch::EpisodeIds, "The episode id each slot plays (a copy).")
      .def("_buffer_address", &PyEnvBatch::BufferAddress)
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PyEnvBatch& e, py::args) { e.Close(); });

  py::class_<PyPolicy>(m, "Policy", "A checkpoint's network deciding greedily (load_policy).")
      .def("act", &PyPolicy::Act, py::arg("observation"),
           "The greedy candidate index of every state of an observation dict (-1: none).")
      .def("forward", &PyPolicy::Forward, py::arg("observation"),
           "(log_probs (num_candidates), values (num_states)) of an observation dict.")
      .def_property_readonly("path", &PyPolicy::path)
      .def_property_readonly("setting", &PyPolicy::setting)
      .def_property_readonly("notes", &PyPolicy::notes);
  m.def(
      "load_policy",
      [](const std::string& path, const py::object& setting) {
        return std::make_unique<PyPolicy>(path, setting);
      },
      py::arg("path"), py::arg("setting") = py::none(),
      "Loads a checkpoint (`packtree train`) for `setting` (default: the one it was trained on).");
}

}  // namespace packtree::python
