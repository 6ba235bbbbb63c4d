// Test support: turns a checkpoint written by this build (schema version 2) into the schema
// version 1 file packtree train wrote before the named fields, so tests can cover the migration
// with fresh files (the committed models/*.h5 are the real version 1 files,
// model_migration_test.cc).
#pragma once

#include <string>

#include "core/status.h"

namespace packtree::model::testing {

enum class Version1Layout {
  kWallTimeOnly,  // the first layout (commits before 5758e0e): counters end at the wall time
  kTimeSplit,     // the second: the wall time, then its rollout/update/validation/split parts
};

// Rewrites `path` in place: the named rollout and time fields (slot_episodes, slot_action_counts,
// slot_actions, *_ms) become one positional int64 dataset `counters` in `layout`, followed by
// `extra` further zeros (to make a damaged file), schema_version becomes 1, and the file is
// resealed.
Status RewriteAsVersion1(const std::string& path, Version1Layout layout, int extra = 0);

}  // namespace packtree::model::testing
