// Fuzz target: the checkpoint loader (model/checkpoint.h LoadCheckpoint) on arbitrary bytes,
// seeded with small valid checkpoints. Properties: no crash, no sanitizer report in our code; an
// error names the file; a checkpoint that loads has one shape per parameter name, a parameter
// buffer of exactly sum(rows x cols) floats and optimizer moments of the same size (or empty).
// The same bytes are also loaded against the expected layout of the first seed.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "model/checkpoint.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace packtree;
  const std::string& path = fuzz::WriteInput("checkpoint", data, size);
  StatusOr<model::Checkpoint> c = model::LoadCheckpoint(path);
  if (!c.ok()) {
    PACKTREE_FUZZ_CHECK(c.status().message().find(path) != std::string::npos, c.status().message());
  } else {
    const size_t k = c->param_names.size();
    PACKTREE_FUZZ_CHECK(c->param_rows.size() == k && c->param_cols.size() == k, "shapes");
    int64_t total = 0;
    for (size_t i = 0; i < k; ++i) {
      PACKTREE_FUZZ_CHECK(c->param_rows[i] >= 0 && c->param_cols[i] >= 0, "negative shape");
      total += static_cast<int64_t>(c->param_rows[i]) * c->param_cols[i];
    }
    PACKTREE_FUZZ_CHECK(static_cast<int64_t>(c->params.size()) == total, "params size");
    PACKTREE_FUZZ_CHECK(c->adam_m.empty() || c->adam_m.size() == c->params.size(), "adam_m size");
    PACKTREE_FUZZ_CHECK(c->adam_v.empty() || c->adam_v.size() == c->params.size(), "adam_v size");
  }
  static const std::vector<std::string> names = {"w", "b"};
  static const std::vector<int32_t> rows = {3, 1}, cols = {2, 2};
  StatusOr<model::Checkpoint> e = model::LoadCheckpoint(path, names, rows, cols);
  if (!e.ok())
    PACKTREE_FUZZ_CHECK(e.status().message().find(path) != std::string::npos, e.status().message());
  return 0;
}
