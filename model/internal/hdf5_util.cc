#include "model/internal/hdf5_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

namespace packtree::model::internal {

void SilenceHdf5Errors() {
  thread_local bool silenced = false;
  if (!silenced) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    silenced = true;
  }
}

bool FileExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

Handle FixedStringType(size_t width) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), std::max<size_t>(1, width));
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  return type;
}

Status WriteStringAttribute(hid_t object, const char* name, const std::string& value) {
  Handle type = FixedStringType(value.size());
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(object, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid()) return IoError(std::string("cannot create attribute ") + name);
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  if (H5Awrite(attr.get(), type.get(), padded.data()) < 0)
    return IoError(std::string("cannot write attribute ") + name);
  return Status::Ok();
}

StatusOr<std::string> ReadStringAttribute(hid_t object, const char* name, uint64_t max_bytes) {
  if (H5Aexists(object, name) <= 0) return NotFound(std::string("no attribute '") + name + "'");
  Handle attr(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
  Handle type(attr.valid() ? H5Aget_type(attr.get()) : -1, H5Tclose);
  if (!attr.valid() || !type.valid() || H5Tget_class(type.get()) != H5T_STRING ||
      H5Tis_variable_str(type.get()) > 0)
    return DataLoss(std::string("attribute '") + name + "' is not a fixed-length string");
  // One value only (a damaged dataspace with more would overrun `value`), of a sane width.
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
    return DataLoss(std::string("attribute '") + name + "' is not a single string");
  const size_t size = H5Tget_size(type.get());
  if (size == 0 || size > max_bytes)
    return DataLoss(std::string("attribute '") + name + "' claims a string of " +
                    std::to_string(size) + " bytes");
  std::string value(size, '\0');
  if (H5Aread(attr.get(), type.get(), value.data()) < 0)
    return DataLoss(std::string("cannot read attribute '") + name + "'");
  value.resize(std::strlen(value.c_str()));  // NULLPAD
  return value;
}

bool ReadWholeFile(const std::string& path, std::string* out) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  out->clear();
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out->append(buf, n);
  const bool ok = !std::ferror(f);
  std::fclose(f);
  return ok;
}

void PutLe(unsigned char* out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out[i] = static_cast<unsigned char>(v >> (8 * i));
}

uint64_t GetLe(const unsigned char* in, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= uint64_t{in[i]} << (8 * i);
  return v;
}

Status ReplaceTrailer(
    const std::string& path, const std::string& where, const char* magic, size_t trailer_bytes,
    const std::function<void(const char* data, size_t length, unsigned char* trailer)>& fill) {
  std::string bytes;
  if (!ReadWholeFile(path, &bytes)) return IoError(where + "cannot read the file to seal it");
  size_t length = bytes.size();
  if (length >= trailer_bytes &&
      std::memcmp(bytes.data() + length - trailer_bytes, magic, 8) == 0) {
    const uint64_t old =
        GetLe(reinterpret_cast<const unsigned char*>(bytes.data()) + length - trailer_bytes + 8, 8);
    if (old <= length - trailer_bytes) length = old;  // replace the old trailer
  }
  std::vector<unsigned char> trailer(trailer_bytes, 0);
  std::memcpy(trailer.data(), magic, 8);
  PutLe(trailer.data() + 8, length, 8);
  fill(bytes.data(), length, trailer.data());
  if (::truncate(path.c_str(), static_cast<off_t>(length)) != 0)
    return IoError(where + "cannot rewrite the trailer");
  std::FILE* f = std::fopen(path.c_str(), "ab");
  if (!f) return IoError(where + "cannot open to append the trailer");
  const bool ok = std::fwrite(trailer.data(), 1, trailer.size(), f) == trailer.size();
  if (std::fclose(f) != 0 || !ok) return IoError(where + "cannot append the trailer (disk full?)");
  return Status::Ok();
}

ReproducibleFile CreateReproducibleFile(const std::string& path) {
  Handle fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  H5Pset_obj_track_times(fcpl.get(), false);
  ReproducibleFile f;
  f.file = Handle(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), H5Fclose);
  f.dcpl = Handle(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_obj_track_times(f.dcpl.get(), false);
  return f;
}

bool CommitTemporaryFile(bool ok, const std::string& temp, const std::string& path) {
  if (ok) {  // the bytes must be on disk before the rename makes them the file
    const int fd = ::open(temp.c_str(), O_RDONLY);
    ok = fd >= 0 && ::fsync(fd) == 0;
    if (fd >= 0) ::close(fd);
  }
  if (!ok || std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    return false;
  }
  return true;
}

}  // namespace packtree::model::internal
