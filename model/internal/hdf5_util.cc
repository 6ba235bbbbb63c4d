#include "model/internal/hdf5_util.h"

#include <sys/stat.h>

#include <algorithm>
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

}  // namespace packtree::model::internal
