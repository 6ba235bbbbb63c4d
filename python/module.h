// Shared pieces of the packtree Python module (python/module*.cc, docs/python.md).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>
#include <vector>

#include "core/setting.h"
#include "core/status.h"

namespace packtree::python {

namespace py = pybind11;

// Raises the Python exception of `status`'s code (packtree.Error and its subclasses, which also
// derive from the matching built-in: InvalidArgumentError is a ValueError, NotFoundError a
// FileNotFoundError, ...) with the Status's one-line message. Precondition: !status.ok().
[[noreturn]] void ThrowStatus(const Status& status);
inline void ThrowIfError(const Status& status) {
  if (!status.ok()) ThrowStatus(status);
}
template <typename T>
T ValueOrThrow(StatusOr<T>&& value) {
  if (!value.ok()) ThrowStatus(value.status());
  return std::move(value).value();
}
// Raises packtree.InvalidArgumentError (a ValueError) with `message`.
[[noreturn]] void ThrowInvalidArgument(const std::string& message);

// A Python Setting: the resolved packtree::Setting and how it was made (preset + overrides), so
// it can be passed on to calls that take a preset name and overrides (evaluate).
struct PySetting {
  std::string preset;
  std::vector<std::string> overrides;  // key=value, in order
  Setting setting;
};

// A 1-D or 2-D NumPy array over `data` that does not copy: `owner` (a Python object holding
// the memory) becomes the array's base and is kept alive by it. Read-only.
inline py::array ReadOnly(py::array a) {
  a.attr("setflags")(py::arg("write") = false);
  return a;
}
template <typename T>
py::array View(const T* data, std::vector<py::ssize_t> shape, py::handle owner) {
  return ReadOnly(py::array_t<T>(std::move(shape), data, owner));
}

// A copy of `v` as a 1-D NumPy array.
template <typename T>
py::array_t<T> Copy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

void BindModule(py::module_& m);  // module.cc: everything below and the rest
void BindEnv(py::module_& m);     // module_env.cc: EnvBatch, observations, policies
void BindIo(py::module_& m);      // module_io.cc: sequence / placement CSV, replay files

}  // namespace packtree::python
