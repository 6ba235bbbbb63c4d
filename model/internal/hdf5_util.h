// HDF5 plumbing shared by the checkpoint file (model/checkpoint.cc), the replay file
// (train/internal/replay_schema.h) and the deploy bundle (deploy/runtime/bundle.cc): error-stack
// silencing, an owning identifier, fixed-length UTF-8 string attributes, the root-level writer and
// reader, and the pieces of a file with a trailer (whole-file read, little-endian fields, the
// trailer's replacement, the atomic write's commit). Internal: not part of the model layer's
// interface (only .cc files include it).
#pragma once

#include <hdf5.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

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

// ---- files with a trailer (checkpoints, deploy bundles) ----

// Reads the whole file at `path` into *out; false when it cannot be opened or read.
bool ReadWholeFile(const std::string& path, std::string* out);
// Little-endian unsigned integers of `bytes` bytes (<= 8).
void PutLe(unsigned char* out, uint64_t v, int bytes);
uint64_t GetLe(const unsigned char* in, int bytes);

// Appends a trailer of trailer_bytes bytes to the file at `path`, replacing one that is there: a
// trailer starts with the 8-byte `magic` and the uint64 LE length of the data before it; when the
// file ends in the magic and a length that fits, the data is what that length says, else the
// whole file. fill(data, length, trailer) writes the trailer's bytes from offset 16 on. IoError
// (`where` + what failed).
Status ReplaceTrailer(
    const std::string& path, const std::string& where, const char* magic, size_t trailer_bytes,
    const std::function<void(const char* data, size_t length, unsigned char* trailer)>& fill);

// A new HDF5 file at `path` (truncated if it exists) whose object times are not recorded, and the
// dataset creation properties that do the same for its datasets: the same content gives the same
// bytes. `file` is invalid when the file cannot be created.
struct ReproducibleFile {
  Handle file, dcpl;
};
ReproducibleFile CreateReproducibleFile(const std::string& path);

// The atomic write's last step: fsync `temp`, then rename it over `path`. When ok is false on
// entry or a step fails, removes temp and returns false.
bool CommitTemporaryFile(bool ok, const std::string& temp, const std::string& path);

// ---- root-level attributes and 1-D datasets ----

// Writes scalar attributes and 1-D datasets at the root of `file`; after a failure the rest are
// skipped and ok stays false.
struct Hdf5Writer {
  hid_t file;
  hid_t dcpl;  // time tracking off
  bool ok = true;

  void Dataset(const char* name, hid_t file_type, hid_t mem_type, const void* data, hsize_t n) {
    if (!ok) return;
    Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Handle ds(H5Dcreate2(file, name, file_type, space.get(), H5P_DEFAULT, dcpl, H5P_DEFAULT),
              H5Dclose);
    ok = ds.valid() &&
         (n == 0 || H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0);
  }
  void Attribute(const char* name, hid_t file_type, hid_t mem_type, const void* value) {
    if (!ok) return;
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle attr(H5Acreate2(file, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    ok = attr.valid() && H5Awrite(attr.get(), mem_type, value) >= 0;
  }
  void StringAttribute(const char* name, const std::string& value) {
    if (!ok) return;
    ok = WriteStringAttribute(file, name, value).ok();
  }
  void Strings(const char* name, const std::vector<std::string>& values) {
    if (!ok) return;
    size_t width = 1;
    for (const auto& v : values) width = std::max(width, v.size());
    std::vector<char> buffer(width * values.size(), '\0');
    for (size_t i = 0; i < values.size(); ++i)
      std::memcpy(buffer.data() + i * width, values[i].data(), values[i].size());
    Handle type = FixedStringType(width);
    Dataset(name, type.get(), type.get(), buffer.data(), values.size());
  }
};

// Reads scalar attributes and 1-D datasets at the root of `file`, keeping the first failure in
// `status` (DataLoss: `where` + what is wrong, e.g. "missing dataset NAME"); after it the rest
// are skipped. Every size is checked against file_bytes first (the formats are uncompressed).
struct Hdf5Reader {
  hid_t file;
  std::string where;  // e.g. "checkpoint PATH: "
  Status status;
  uint64_t file_bytes = 0;  // no uncompressed dataset can be larger

  bool FitsInFile(const char* name, hsize_t n, size_t element) {
    if (n > 0 && (n > file_bytes / std::max<size_t>(element, 1)))
      return Fail(std::string("dataset ") + name + " claims " + std::to_string(n) +
                  " elements, more than the file holds (corrupt file)");
    return true;
  }

  // The file's own element type and element count must fit in the file: HDF5 sizes its read and
  // conversion buffers from them, so a damaged header could otherwise ask for petabytes.
  bool StoredFits(const char* name, hid_t file_type, hid_t space) {
    const size_t width = file_type >= 0 ? H5Tget_size(file_type) : 0;
    const hssize_t n = space >= 0 ? H5Sget_simple_extent_npoints(space) : -1;
    if (width == 0 || n < 0) return Fail(std::string(name) + " has an unreadable type or shape");
    return FitsInFile(name, static_cast<hsize_t>(n), width);
  }

  bool Fail(const std::string& what) {
    if (status.ok()) status = DataLoss(where + what);
    return false;
  }
  // Reads a 1-D dataset of any length into `out` (sized here).
  template <typename T>
  bool Dataset(const char* name, hid_t mem_type, std::vector<T>* out) {
    if (!status.ok()) return false;
    if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
      return Fail(std::string("missing dataset ") + name);
    Handle ds(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
    Handle space(ds.valid() ? H5Dget_space(ds.get()) : -1, H5Sclose);
    if (!space.valid() || H5Sget_simple_extent_ndims(space.get()) != 1)
      return Fail(std::string("dataset ") + name + " is not 1-D");
    hsize_t n = 0;
    H5Sget_simple_extent_dims(space.get(), &n, nullptr);
    Handle file_type(H5Dget_type(ds.get()), H5Tclose);
    if (!FitsInFile(name, n, sizeof(T)) || !StoredFits(name, file_type.get(), space.get()))
      return false;
    out->resize(n);
    if (n > 0 && H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out->data()) < 0)
      return Fail(std::string("cannot read dataset ") + name + " (corrupt file?)");
    return true;
  }
  bool Strings(const char* name, std::vector<std::string>* out) {
    if (!status.ok()) return false;
    if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
      return Fail(std::string("missing dataset ") + name);
    Handle ds(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
    Handle type(ds.valid() ? H5Dget_type(ds.get()) : -1, H5Tclose);
    Handle space(ds.valid() ? H5Dget_space(ds.get()) : -1, H5Sclose);
    if (!type.valid() || H5Tget_class(type.get()) != H5T_STRING ||
        H5Tis_variable_str(type.get()) > 0 || !space.valid() ||
        H5Sget_simple_extent_ndims(space.get()) != 1)
      return Fail(std::string("dataset ") + name + " is not a list of fixed-length strings");
    hsize_t n = 0;
    H5Sget_simple_extent_dims(space.get(), &n, nullptr);
    const size_t width = H5Tget_size(type.get());
    if (!FitsInFile(name, n, width)) return false;
    std::vector<char> buffer(width * n + 1, '\0');
    if (n > 0 && H5Dread(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0)
      return Fail(std::string("cannot read dataset ") + name + " (corrupt file?)");
    out->clear();
    for (hsize_t i = 0; i < n; ++i) {
      const char* s = buffer.data() + i * width;
      out->emplace_back(s, strnlen(s, width));
    }
    return true;
  }
  bool Attribute(const char* name, hid_t mem_type, void* value) {
    if (!status.ok()) return false;
    if (H5Aexists(file, name) <= 0) return Fail(std::string("missing attribute ") + name);
    Handle attr(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
    if (!attr.valid()) return Fail(std::string("cannot read attribute ") + name);
    if (!OneElement(name, attr.get())) return false;
    if (H5Aread(attr.get(), mem_type, value) < 0)
      return Fail(std::string("cannot read attribute ") + name);
    return true;
  }
  // Attributes are read into one value: a damaged dataspace with more elements would overrun it.
  bool OneElement(const char* name, hid_t attr) {
    Handle type(H5Aget_type(attr), H5Tclose);
    Handle space(H5Aget_space(attr), H5Sclose);
    if (!StoredFits(name, type.get(), space.get())) return false;
    if (H5Sget_simple_extent_npoints(space.get()) != 1)
      return Fail(std::string("attribute ") + name + " is not a single value");
    return true;
  }
  bool StringAttribute(const char* name, std::string* out) {
    if (!status.ok()) return false;
    StatusOr<std::string> value = ReadStringAttribute(file, name, file_bytes);
    if (!value.ok()) return Fail(value.status().message());
    *out = std::move(*value);
    return true;
  }
};

}  // namespace packtree::model::internal
