// The packtree Python module: exceptions, settings, evaluation (docs/python.md). The batched
// environment and the policies are in module_env.cc, the files in module_io.cc.
#include "python/module.h"

#include <pybind11/stl.h>

#include <sstream>

#include "rollout/evaluation.h"

namespace packtree::python {

namespace {

// The exception class of every StatusCode, made once at import (packtree.Error and subclasses).
PyObject* g_errors[static_cast<int>(StatusCode::kInternal) + 1] = {};

PyObject* NewError(py::module_& m, const char* name, PyObject* base, PyObject* builtin,
                   const char* doc) {
  py::tuple bases = builtin ? py::make_tuple(py::handle(base), py::handle(builtin))
                            : py::make_tuple(py::handle(base));
  const std::string qualified = std::string("packtree.") + name;
  PyObject* cls = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases.ptr(), nullptr);
  if (cls == nullptr) throw py::error_already_set();
  m.add_object(name, py::handle(cls));
  return cls;
}

void BindErrors(py::module_& m) {
  PyObject* base = NewError(m, "Error", PyExc_RuntimeError, nullptr,
                            "Base class of every error packtree raises from C++.");
  auto set = [&](StatusCode code, const char* name, PyObject* builtin, const char* doc) {
    g_errors[static_cast<int>(code)] = NewError(m, name, base, builtin, doc);
  };
  set(StatusCode::kInvalidArgument, "InvalidArgumentError", PyExc_ValueError,
      "A bad argument, setting, file content or field.");
  set(StatusCode::kNotFound, "NotFoundError", PyExc_FileNotFoundError,
      "A file or named thing that does not exist.");
  set(StatusCode::kOutOfRange, "OutOfRangeError", PyExc_IndexError,
      "An index (an action, a sequence) outside its range.");
  set(StatusCode::kDataLoss, "DataLossError", nullptr, "A damaged or truncated file.");
  set(StatusCode::kIoError, "IoError", PyExc_OSError, "A read or write that failed.");
  set(StatusCode::kCapacityExceeded, "CapacityExceededError", nullptr,
      "A fixed capacity of the setting overflowed (the message names the field).");
  set(StatusCode::kFailedPrecondition, "FailedPreconditionError", nullptr,
      "A call in the wrong state (e.g. stepping a closed EnvBatch).");
  g_errors[static_cast<int>(StatusCode::kInternal)] = base;
}

std::vector<std::string> OverrideList(const py::object& overrides) {
  std::vector<std::string> out;
  if (overrides.is_none()) return out;
  if (py::isinstance<py::dict>(overrides)) {
    for (auto [key, value] : overrides.cast<py::dict>()) {
      std::string v;
      if (py::isinstance<py::bool_>(value))
        v = value.cast<bool>() ? "true" : "false";
      else
        v = py::str(value).cast<std::string>();
      out.push_back(py::str(key).cast<std::string>() + "=" + v);
    }
    return out;
  }
  if (py::isinstance<py::str>(overrides))
    ThrowInvalidArgument("overrides must be a dict {key: value} or a list of 'key=value'");
  for (auto item : overrides) out.push_back(py::str(item).cast<std::string>());
  return out;
}

PySetting MakeSetting(const std::string& preset, const py::object& overrides) {
  PySetting s{preset, OverrideList(overrides), {}};
  s.setting = ValueOrThrow(ResolveSetting(preset, s.overrides));
  return s;
}

std::string Repr(const PySetting& s) {
  std::ostringstream o;
  o << "packtree.Setting('" << s.preset << "'";
  if (!s.overrides.empty()) {
    o << ", overrides=[";
    for (size_t k = 0; k < s.overrides.size(); ++k) o << (k ? ", '" : "'") << s.overrides[k] << "'";
    o << "]";
  }
  o << ")";
  return o.str();
}

void BindSetting(py::module_& m) {
  m.def("presets", &NamedSettingNames, "The names of the preset settings (docs/settings.md).");
  py::class_<PySetting>(m, "Setting",
                        "A packing problem: a named preset with key=value overrides applied in "
                        "order and validated (the rules of `packtree --set`).")
      .def(py::init(&MakeSetting), py::arg("preset"), py::arg("overrides") = py::none(),
           "overrides: a dict {key: value} or a list of 'key=value' strings, e.g. "
           "{'scheme': 'ev', 'capacity.max_candidates': 200}.")
      .def_readonly("preset", &PySetting::preset)
      .def_readonly("overrides", &PySetting::overrides)
      .def_property_readonly("name", [](const PySetting& s) { return s.setting.name; })
      .def_property_readonly("bin",
                             [](const PySetting& s) {
                               const Size3& b = s.setting.bin;
                               return py::make_tuple(b.l, b.w, b.h);
                             })
      .def_property_readonly("orientations",
                             [](const PySetting& s) { return s.setting.orientation_count; })
      .def_property_readonly("stability",
                             [](const PySetting& s) { return ToString(s.setting.stability); })
      .def_property_readonly("scheme",
                             [](const PySetting& s) { return ToString(s.setting.scheme); })
      .def_property_readonly("item_source",
                             [](const PySetting& s) { return ToString(s.setting.items.kind); })
      .def_property_readonly("sequence_length",
                             [](const PySetting& s) { return s.setting.items.sequence_length; })
      .def_property_readonly("max_items",
                             [](const PySetting& s) { return s.setting.capacity.max_items; })
      .def_property_readonly("max_candidates",
                             [](const PySetting& s) { return s.setting.capacity.max_leaves(); })
      .def("describe", [](const PySetting& s) { return s.setting.Describe(); })
      .def("definition", [](const PySetting& s) { return s.setting.Definition(); })
      .def("__repr__", &Repr);
}

// packtree.evaluate: rollout::Evaluate, the code of `packtree eval`, with the GIL released.
py::object Evaluate(const py::object& setting, const std::string& policy,
                    const py::object& sequences, const py::object& count, uint64_t seed,
                    int threads, int64_t first, const std::string& density, bool end_on_fallback,
                    const py::object& dump) {
  rollout::EvalRequest request;
  if (py::isinstance<PySetting>(setting)) {
    const auto& s = setting.cast<const PySetting&>();
    request.setting = s.preset;
    request.overrides = s.overrides;
  } else {
    request.setting = setting.cast<std::string>();
  }
  request.policy = policy;
  if (!sequences.is_none()) request.sequences = py::str(sequences).cast<std::string>();
  if (!count.is_none()) request.count = count.cast<int64_t>();
  request.seed = seed;
  if (threads < 0) ThrowInvalidArgument("threads must be >= 0 (0: all cores)");
  request.threads = threads;
  request.first = first;
  request.density = density;
  request.end_on_fallback = end_on_fallback;
  if (!dump.is_none()) request.dump = py::str(dump).cast<std::string>();
  std::vector<std::string> notes;
  rollout::EvalHooks hooks;
  hooks.note = [&notes](const std::string& note) { notes.push_back(note); };
  StatusOr<rollout::EvalRun> run = InvalidArgument("not run");
  {
    py::gil_scoped_release release;
    run = rollout::Evaluate(request, hooks);
  }
  py::object warn = py::module_::import("warnings").attr("warn");
  for (const std::string& note : notes) warn(note);
  if (!run.ok()) ThrowStatus(run.status());
  return py::module_::import("json").attr("loads")(rollout::EvalJson(request, *run).dump());
}

}  // namespace

void ThrowStatus(const Status& status) {
  PyObject* cls = g_errors[static_cast<int>(status.code())];
  if (cls == nullptr) cls = g_errors[static_cast<int>(StatusCode::kInternal)];
  PyErr_SetString(cls, status.message().c_str());
  throw py::error_already_set();
}

void ThrowInvalidArgument(const std::string& message) { ThrowStatus(InvalidArgument(message)); }

void BindModule(py::module_& m) {
  m.doc() = "packtree: batched online 3D bin packing environments (docs/python.md)";
  BindErrors(m);
  BindSetting(m);
  m.def("evaluate", &Evaluate, py::arg("setting"), py::arg("policy") = "heuristic:first-fit",
        py::kw_only(), py::arg("sequences") = py::none(), py::arg("count") = py::none(),
        py::arg("seed") = 1, py::arg("threads") = 0, py::arg("first") = 0,
        py::arg("density") = "file", py::arg("end_on_fallback") = false,
        py::arg("dump") = py::none(),
        "Runs `packtree eval` (the same C++ code, rollout::Evaluate) and returns the dict that "
        "`packtree eval --json` prints. policy: 'heuristic:NAME' or a checkpoint FILE.h5.");
  BindEnv(m);
  BindIo(m);
}

}  // namespace packtree::python

PYBIND11_MODULE(_packtree, m) { packtree::python::BindModule(m); }
