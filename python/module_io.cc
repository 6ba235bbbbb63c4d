// Files from Python: sequence and placement CSV (core/formats.h) as columns, generated sequences,
// and replay files (train/replay_io.h) as NumPy arrays.
#include <pybind11/stl.h>

#include "core/formats.h"
#include "core/item_source.h"
#include "python/module.h"
#include "train/replay_io.h"

namespace packtree::python {

namespace {

template <typename T, typename F>
py::array_t<T> Column(py::ssize_t n, F&& value) {
  py::array_t<T> a(n);
  T* p = a.mutable_data();
  for (py::ssize_t k = 0; k < n; ++k) p[k] = value(k);
  return a;
}

// The rows of a file of sequences (or placements) in file order: (sequence, index in it).
template <typename Seq>
std::vector<std::pair<size_t, size_t>> Rows(const std::vector<Seq>& groups) {
  std::vector<std::pair<size_t, size_t>> rows;
  for (size_t s = 0; s < groups.size(); ++s)
    for (size_t i = 0; i < groups[s].size(); ++i) rows.push_back({s, i});
  return rows;
}

template <typename Seq>
py::dict GroupColumns(const std::vector<int64_t>& ids, const std::vector<Seq>& groups) {
  const auto rows = Rows(groups);
  const auto n = static_cast<py::ssize_t>(rows.size());
  py::dict d;
  d["seq"] = Column<int64_t>(n, [&](py::ssize_t k) { return ids[rows[k].first]; });
  d["idx"] =
      Column<int32_t>(n, [&](py::ssize_t k) { return static_cast<int32_t>(rows[k].second); });
  return d;
}

py::dict SequenceColumns(const SequenceFile& f) {
  py::dict d = GroupColumns(f.ids, f.sequences);
  const auto rows = Rows(f.sequences);
  const auto n = static_cast<py::ssize_t>(rows.size());
  auto item = [&](py::ssize_t k) -> const Item& {
    return f.sequences[rows[k].first][rows[k].second];
  };
  d["l"] = Column<int32_t>(n, [&](py::ssize_t k) { return item(k).size.l; });
  d["w"] = Column<int32_t>(n, [&](py::ssize_t k) { return item(k).size.w; });
  d["h"] = Column<int32_t>(n, [&](py::ssize_t k) { return item(k).size.h; });
  d["density"] = Column<float>(n, [&](py::ssize_t k) { return item(k).density; });
  d["has_density"] = f.has_density;
  return d;
}

py::dict PlacementColumns(const PlacementFile& f) {
  py::dict d = GroupColumns(f.ids, f.placements);
  const auto rows = Rows(f.placements);
  const auto n = static_cast<py::ssize_t>(rows.size());
  auto box = [&](py::ssize_t k) -> const Box3& {
    return f.placements[rows[k].first][rows[k].second];
  };
  d["x"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).x; });
  d["y"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).y; });
  d["z"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).z; });
  d["l"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).l; });
  d["w"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).w; });
  d["h"] = Column<int32_t>(n, [&](py::ssize_t k) { return box(k).h; });
  return d;
}

// Column `key` of `columns` as n values (a 1-D array-like).
template <typename T>
py::array_t<T> TakeColumn(const py::dict& columns, const char* key, py::ssize_t n) {
  if (!columns.contains(key)) ThrowInvalidArgument(std::string("no column '") + key + "'");
  auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(columns[key]);
  if (!a || a.ndim() != 1 || (n >= 0 && a.shape(0) != n))
    ThrowInvalidArgument(std::string("column '") + key + "' must be 1-D" +
                         (n >= 0 ? " with " + std::to_string(n) + " rows" : std::string()));
  return a;
}

// Groups rows by the seq column (each group contiguous, idx = 0, 1, ...), as the readers do.
// Returns the group of each row; ids receives each group's seq value.
std::vector<size_t> GroupRows(const py::dict& columns, std::vector<int64_t>* ids) {
  const auto seq = TakeColumn<int64_t>(columns, "seq", -1);
  const py::ssize_t n = seq.shape(0);
  const auto idx = TakeColumn<int64_t>(columns, "idx", n);
  std::vector<size_t> group(n);
  for (py::ssize_t k = 0; k < n; ++k) {
    const bool starts = k == 0 || seq.at(k) != seq.at(k - 1);
    if (starts) ids->push_back(seq.at(k));
    const int64_t expected = starts ? 0 : idx.at(k - 1) + 1;
    if (idx.at(k) != expected)
      ThrowInvalidArgument("row " + std::to_string(k) + ": seq " + std::to_string(seq.at(k)) +
                           " has idx " + std::to_string(idx.at(k)) + ", expected " +
                           std::to_string(expected) + " (rows grouped by seq, idx 0, 1, ...)");
    group[k] = ids->size() - 1;
  }
  return group;
}

void WriteSequences(const std::string& path, const py::dict& columns) {
  SequenceFile f;
  const std::vector<size_t> group = GroupRows(columns, &f.ids);
  const auto n = static_cast<py::ssize_t>(group.size());
  const auto l = TakeColumn<int32_t>(columns, "l", n), w = TakeColumn<int32_t>(columns, "w", n),
             h = TakeColumn<int32_t>(columns, "h", n);
  py::array_t<float> density;
  if (columns.contains("density")) density = TakeColumn<float>(columns, "density", n);
  f.sequences.resize(f.ids.size());
  for (py::ssize_t k = 0; k < n; ++k)
    f.sequences[group[k]].push_back(
        Item{{l.at(k), w.at(k), h.at(k)}, density ? density.at(k) : 1.0f});
  ThrowIfError(WriteSequenceCsv(path, f));
}

void WritePlacements(const std::string& path, const py::dict& columns) {
  PlacementFile f;
  const std::vector<size_t> group = GroupRows(columns, &f.ids);
  const auto n = static_cast<py::ssize_t>(group.size());
  py::array_t<int32_t> c[6];
  const char* keys[6] = {"x", "y", "z", "l", "w", "h"};
  for (int i = 0; i < 6; ++i) c[i] = TakeColumn<int32_t>(columns, keys[i], n);
  f.placements.resize(f.ids.size());
  for (py::ssize_t k = 0; k < n; ++k)
    f.placements[group[k]].push_back(
        {c[0].at(k), c[1].at(k), c[2].at(k), c[3].at(k), c[4].at(k), c[5].at(k)});
  ThrowIfError(WritePlacementsCsv(path, f));
}

py::dict GenerateSequenceColumns(const PySetting& setting, uint64_t seed, uint64_t index) {
  SequenceFile f;
  f.ids = {static_cast<int64_t>(index)};
  f.sequences = {ValueOrThrow(GenerateSequence(setting.setting, seed, index))};
  f.has_density = true;
  return SequenceColumns(f);
}

py::dict ReplayDict(const train::ReplayData& r) {
  const py::ssize_t n = r.size();
  py::dict d;
  d["schema_version"] = r.schema_version;
  d["config_json"] = r.config_json;
  d["bin"] = py::make_tuple(r.bin.l, r.bin.w, r.bin.h);
  d["commits"] = r.commits;
  d["episode_id"] = Copy(r.episode_id);
  d["step"] = Copy(r.step);
  d["action"] = Copy(r.action);
  d["heuristic_action"] = Copy(r.heuristic_action);
  d["reward"] = Copy(r.reward);
  d["value"] = Copy(r.value);
  d["log_prob"] = Copy(r.log_prob);
  d["done"] = Copy(r.done).attr("astype")("bool");
  py::array_t<int32_t> placement({n, py::ssize_t{6}}), item({n, py::ssize_t{3}});
  for (py::ssize_t t = 0; t < n; ++t) {
    const Box3& p = r.placement[t];
    const int32_t v[6] = {p.x, p.y, p.z, p.l, p.w, p.h};
    for (int i = 0; i < 6; ++i) placement.mutable_at(t, i) = v[i];
    item.mutable_at(t, 0) = r.item[t].size.l;
    item.mutable_at(t, 1) = r.item[t].size.w;
    item.mutable_at(t, 2) = r.item[t].size.h;
  }
  d["placement"] = placement;
  d["item"] = item;
  d["item_density"] = Column<float>(n, [&](py::ssize_t t) { return r.item[t].density; });
  d["num_boxes"] = Copy(r.num_boxes);
  d["num_candidates"] = Copy(r.num_candidates);
  d["box_begin"] = Copy(r.box_begin);
  d["cand_begin"] = Copy(r.cand_begin);
  d["box_x"] = Copy(r.box_x);
  d["box_y"] = Copy(r.box_y);
  d["box_z"] = Copy(r.box_z);
  d["box_l"] = Copy(r.box_l);
  d["box_w"] = Copy(r.box_w);
  d["box_h"] = Copy(r.box_h);
  d["box_density"] = Copy(r.box_density);
  d["cand_x"] = Copy(r.cand_x);
  d["cand_y"] = Copy(r.cand_y);
  d["cand_z"] = Copy(r.cand_z);
  d["cand_l"] = Copy(r.cand_l);
  d["cand_w"] = Copy(r.cand_w);
  d["cand_h"] = Copy(r.cand_h);
  d["cand_orientation"] = Copy(r.cand_orientation);
  d["cand_source"] = Copy(r.cand_source);
  d["cand_support"] = Copy(r.cand_support);
  d["cand_gap"] = Copy(r.cand_gap);
  const auto& e = r.episodes;
  const auto ne = static_cast<py::ssize_t>(e.size());
  py::dict episodes;
  episodes["episode_id"] = Column<int64_t>(ne, [&](py::ssize_t k) { return e[k].episode_id; });
  episodes["seed"] = Column<uint64_t>(ne, [&](py::ssize_t k) { return e[k].seed; });
  episodes["utilization"] = Column<double>(ne, [&](py::ssize_t k) { return e[k].utilization; });
  episodes["num_packed"] = Column<int32_t>(ne, [&](py::ssize_t k) { return e[k].num_packed; });
  episodes["episode_return"] =
      Column<double>(ne, [&](py::ssize_t k) { return e[k].episode_return; });
  d["episodes"] = episodes;
  return d;
}

}  // namespace

void BindIo(py::module_& m) {
  m.def(
      "read_sequences",
      [](const std::string& path) { return SequenceColumns(ValueOrThrow(ReadSequenceCsv(path))); },
      py::arg("path"),
      "A sequence CSV as columns: seq, idx, l, w, h, density (1 where the file has none) and "
      "has_density.");
  m.def("write_sequences", &WriteSequences, py::arg("path"), py::arg("columns"),
        "Writes columns seq, idx, l, w, h[, density] (rows grouped by seq, idx 0, 1, ...) as a "
        "sequence CSV, atomically.");
  m.def(
      "read_placements",
      [](const std::string& path) {
        return PlacementColumns(ValueOrThrow(ReadPlacementsCsv(path)));
      },
      py::arg("path"), "A placements CSV as columns: seq, idx, x, y, z, l, w, h.");
  m.def("write_placements", &WritePlacements, py::arg("path"), py::arg("columns"),
        "Writes columns seq, idx, x, y, z, l, w, h as a placements CSV, atomically.");
  m.def("generate_sequence", &GenerateSequenceColumns, py::arg("setting"), py::arg("seed"),
        py::arg("index"),
        "Sequence `index` of the setting's generator for `seed` (as `packtree dataset`), as "
        "columns.");
  m.def(
      "read_replay",
      [](const std::string& path) {
        StatusOr<train::ReplayData> r = InvalidArgument("not read");
        {
          py::gil_scoped_release release;
          r = train::ReadReplay(path);
        }
        return ReplayDict(ValueOrThrow(std::move(r)));
      },
      py::arg("path"),
      "A replay file's last commit (docs/replay_format.md) as a dict of NumPy arrays.");
}

}  // namespace packtree::python
