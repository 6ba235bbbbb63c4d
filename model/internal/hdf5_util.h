// HDF5 plumbing shared by the checkpoint file (model/checkpoint.cc) and the replay file
// (train/internal/replay_schema.h): error-stack silencing, an owning identifier, fixed-length UTF-8
// string attributes. Internal: not part of the model layer's interface (only .cc files include it).
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <string>

#include "core/status.h"

namespace packtree::model::internal {

// HDF5 prints its error stack to stderr by default; packtree reports errors as a Status instead.
// The thread-safe library keeps one error stack per thread, so every entry point calls this.
void SilenceHdf5Errors();

// Closes an HDF5 identifier on scope exit (movable, not copyable).
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      Reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = -1;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { Reset(); }
  // Closes now; the closer's result (negative on failure, e.g. a file whose flush failed).
  herr_t Close() {
    herr_t r = 0;
    if (id_ >= 0 && closer_) r = closer_(id_);
    id_ = -1;
    return r;
  }
  void Reset() { (void)Close(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

bool FileExists(const std::string& path);

// A fixed-length, NUL-padded UTF-8 string type of `width` bytes (at least 1).
Handle FixedStringType(size_t width);

// Writes `value` as a scalar fixed-length string attribute `name` of `object` (an empty string is
// stored as one NUL). IoError naming the attribute.
Status WriteStringAttribute(hid_t object, const char* name, const std::string& value);

// Reads the scalar fixed-length string attribute `name` of `object`, of at most max_bytes bytes.
// NotFound ("no attribute 'NAME'") when absent; DataLoss naming the attribute when it is not one
// fixed-length string, claims more than max_bytes, or cannot be read.
StatusOr<std::string> ReadStringAttribute(hid_t object, const char* name, uint64_t max_bytes);

}  // namespace packtree::model::internal
