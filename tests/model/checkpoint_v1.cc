#include "tests/model/checkpoint_v1.h"

#include <hdf5.h>

#include <vector>

#include "model/checkpoint.h"

namespace packtree::model::testing {

Status RewriteAsVersion1(const std::string& path, Version1Layout layout, int extra) {
  StatusOr<Checkpoint> c = LoadCheckpoint(path);
  if (!c.ok()) return c.status();
  std::vector<int64_t> counters;
  if (!c->slot_episodes.empty()) {
    counters.push_back(static_cast<int64_t>(c->slot_episodes.size()));
    counters.insert(counters.end(), c->slot_episodes.begin(), c->slot_episodes.end());
    for (const auto& actions : c->slot_actions) {
      counters.push_back(static_cast<int64_t>(actions.size()));
      counters.insert(counters.end(), actions.begin(), actions.end());
    }
    counters.push_back(c->wall_ms);
    if (layout == Version1Layout::kTimeSplit)
      for (int64_t v : {c->rollout_ms, c->update_ms, c->validation_ms, c->split_since_ms})
        counters.push_back(v);
  }
  counters.resize(counters.size() + extra, 0);
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) return IoError(path + ": cannot open to rewrite");
  bool ok = true;
  for (const char* name : {"slot_episodes", "slot_action_counts", "slot_actions"})
    ok = ok && H5Ldelete(f, name, H5P_DEFAULT) >= 0;
  for (const char* name : {"wall_ms", "rollout_ms", "update_ms", "validation_ms", "split_since_ms"})
    ok = ok && H5Adelete(f, name) >= 0;
  const hsize_t n = counters.size();
  hid_t space = H5Screate_simple(1, &n, nullptr);
  hid_t ds = H5Dcreate2(f, "counters", H5T_STD_I64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ok = ok && ds >= 0 &&
       (n == 0 ||
        H5Dwrite(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counters.data()) >= 0);
  H5Dclose(ds);
  H5Sclose(space);
  const int32_t one = 1;
  hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
  ok = ok && a >= 0 && H5Awrite(a, H5T_NATIVE_INT32, &one) >= 0;
  H5Aclose(a);
  ok = H5Fclose(f) >= 0 && ok;
  if (!ok) return IoError(path + ": cannot rewrite as schema version 1");
  return SealCheckpointFile(path);
}

}  // namespace packtree::model::testing
