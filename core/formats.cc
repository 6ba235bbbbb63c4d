#include "core/formats.h"

#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string_view>

namespace packtree {

namespace {

// Splits `line` at commas into at most `max` fields; returns the count (max + 1 if more).
int SplitFields(std::string_view line, std::string_view* out, int max) {
  int n = 0;
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    const std::string_view f =
        line.substr(start, comma == std::string_view::npos ? line.npos : comma - start);
    if (n == max) return max + 1;
    out[n++] = f;
    if (comma == std::string_view::npos) return n;
    start = comma + 1;
  }
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

bool ParseInt64(std::string_view s, int64_t* v) {
  s = Trim(s);
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return ec == std::errc() && p == s.data() + s.size();
}

bool ParseFloat(std::string_view s, float* v) {
  s = Trim(s);
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return ec == std::errc() && p == s.data() + s.size();
}

StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return IoError(path + ": read error");
  return ss.str();
}

// Reads a CSV whose header is `columns` (optionally followed by `optional`); calls row(line_no,
// fields, n_fields) for each data row. Rows are grouped by the first column (seq) and the second
// (idx) must count 0, 1, 2, ... within a group; `begin_group(id)` is called at each new group.
template <typename BeginGroup, typename Row>
Status ReadGroupedCsv(const std::string& path, const std::vector<std::string_view>& columns,
                      std::string_view optional, bool* has_optional, BeginGroup begin_group,
                      Row row) {
  PACKTREE_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(path));
  std::string_view all(text);
  size_t pos = 0;
  int64_t line_no = 0;
  bool header_seen = false;
  const int n_required = static_cast<int>(columns.size());
  int n_expected = n_required;
  int64_t current_seq = 0, next_idx = 0;
  bool in_group = false;
  std::vector<int64_t> finished_ids;
  std::string_view fields[16];
  auto at = [&](int64_t line) { return path + ":" + std::to_string(line) + ": "; };
  while (pos < all.size()) {
    size_t nl = all.find('\n', pos);
    const bool last_without_newline = nl == std::string_view::npos;
    std::string_view line = all.substr(pos, last_without_newline ? all.npos : nl - pos);
    pos = last_without_newline ? all.size() : nl + 1;
    ++line_no;
    line = Trim(line);
    if (line.empty()) continue;
    const int nf = SplitFields(line, fields, 15);
    if (!header_seen) {
      header_seen = true;
      bool ok = nf == n_required || (nf == n_required + 1 && !optional.empty());
      for (int i = 0; ok && i < n_required; ++i) ok = Trim(fields[i]) == columns[i];
      if (ok && nf == n_required + 1) ok = Trim(fields[n_required]) == optional;
      if (!ok) {
        std::string want;
        for (auto c : columns) {
          if (!want.empty()) want += ',';
          want += c;
        }
        return InvalidArgument(
            at(line_no) + "header must be '" + want + "'" +
            (optional.empty() ? "" : " optionally followed by '," + std::string(optional) + "'") +
            ", found '" + std::string(line) + "'");
      }
      n_expected = nf;
      if (has_optional) *has_optional = nf == n_required + 1;
      continue;
    }
    if (nf != n_expected)
      return InvalidArgument(at(line_no) + "expected " + std::to_string(n_expected) +
                             " fields, found " +
                             (nf > 15 ? std::string("more than 15") : std::to_string(nf)) +
                             (last_without_newline ? " (truncated last line?)" : ""));
    int64_t seq = 0, idx = 0;
    if (!ParseInt64(fields[0], &seq)) return InvalidArgument(at(line_no) + "seq is not an integer");
    if (!ParseInt64(fields[1], &idx)) return InvalidArgument(at(line_no) + "idx is not an integer");
    if (!in_group || seq != current_seq) {
      for (int64_t id : finished_ids)
        if (id == seq)
          return InvalidArgument(at(line_no) + "seq " + std::to_string(seq) +
                                 " appears again after other sequences (rows must be grouped)");
      if (in_group) finished_ids.push_back(current_seq);
      in_group = true;
      current_seq = seq;
      next_idx = 0;
      begin_group(seq);
    }
    if (idx != next_idx)
      return InvalidArgument(at(line_no) + "idx " + std::to_string(idx) +
                             " out of order (expected " + std::to_string(next_idx) + " in seq " +
                             std::to_string(seq) + ")");
    ++next_idx;
    PACKTREE_RETURN_IF_ERROR(row(at(line_no), fields, nf));
  }
  if (!header_seen) return InvalidArgument(path + ":1: empty file (no header)");
  return Status::Ok();
}

}  // namespace

StatusOr<SequenceFile> ReadSequenceCsv(const std::string& path) {
  SequenceFile out;
  Status st = ReadGroupedCsv(
      path, {"seq", "idx", "l", "w", "h"}, "density", &out.has_density,
      [&](int64_t id) {
        out.ids.push_back(id);
        out.sequences.emplace_back();
      },
      [&](const std::string& at, const std::string_view* f, int nf) -> Status {
        int64_t v[3];
        static const char* names[3] = {"l", "w", "h"};
        for (int i = 0; i < 3; ++i) {
          if (!ParseInt64(f[2 + i], &v[i]))
            return InvalidArgument(at + std::string(names[i]) + " is not an integer");
          if (v[i] <= 0)
            return InvalidArgument(at + std::string(names[i]) + " must be positive, found " +
                                   std::to_string(v[i]));
          if (v[i] > (1 << 20))
            return InvalidArgument(at + std::string(names[i]) + " is larger than 2^20");
        }
        Item it;
        it.size = {static_cast<int32_t>(v[0]), static_cast<int32_t>(v[1]),
                   static_cast<int32_t>(v[2])};
        if (nf == 6) {
          if (!ParseFloat(f[5], &it.density))
            return InvalidArgument(at + "density is not a number");
          if (!(it.density > 0.0f) || it.density > 1e30f)
            return InvalidArgument(at + "density must be positive and finite");
        }
        out.sequences.back().push_back(it);
        return Status::Ok();
      });
  if (!st.ok()) return st;
  return out;
}

Status WriteSequenceCsv(const std::string& path, const SequenceFile& file) {
  bool density = false;
  for (const auto& s : file.sequences)
    for (const auto& it : s) density |= it.density != 1.0f;
  std::string out = density ? "seq,idx,l,w,h,density\n" : "seq,idx,l,w,h\n";
  char buf[128];
  for (size_t k = 0; k < file.sequences.size(); ++k)
    for (size_t i = 0; i < file.sequences[k].size(); ++i) {
      const Item& it = file.sequences[k][i];
      int n =
          std::snprintf(buf, sizeof buf, "%lld,%zu,%d,%d,%d", static_cast<long long>(file.ids[k]),
                        i, it.size.l, it.size.w, it.size.h);
      out.append(buf, n);
      if (density) {
        n = std::snprintf(buf, sizeof buf, ",%.9g", static_cast<double>(it.density));
        out.append(buf, n);
      }
      out.push_back('\n');
    }
  return WriteFileAtomically(path, out);
}

StatusOr<PlacementFile> ReadPlacementsCsv(const std::string& path) {
  PlacementFile out;
  Status st = ReadGroupedCsv(
      path, {"seq", "idx", "x", "y", "z", "l", "w", "h"}, "", nullptr,
      [&](int64_t id) {
        out.ids.push_back(id);
        out.placements.emplace_back();
      },
      [&](const std::string& at, const std::string_view* f, int) -> Status {
        static const char* names[6] = {"x", "y", "z", "l", "w", "h"};
        int64_t v[6];
        for (int i = 0; i < 6; ++i) {
          if (!ParseInt64(f[2 + i], &v[i]))
            return InvalidArgument(at + std::string(names[i]) + " is not an integer");
          if (v[i] < (i < 3 ? 0 : 1) || v[i] > (1 << 20))
            return InvalidArgument(at + std::string(names[i]) +
                                   " out of range: " + std::to_string(v[i]));
        }
        out.placements.back().push_back({static_cast<int32_t>(v[0]), static_cast<int32_t>(v[1]),
                                         static_cast<int32_t>(v[2]), static_cast<int32_t>(v[3]),
                                         static_cast<int32_t>(v[4]), static_cast<int32_t>(v[5])});
        return Status::Ok();
      });
  if (!st.ok()) return st;
  return out;
}

Status WritePlacementsCsv(const std::string& path, const PlacementFile& file) {
  std::string out = "seq,idx,x,y,z,l,w,h\n";
  char buf[160];
  for (size_t k = 0; k < file.placements.size(); ++k)
    for (size_t i = 0; i < file.placements[k].size(); ++i) {
      const Box3& b = file.placements[k][i];
      const int n =
          std::snprintf(buf, sizeof buf, "%lld,%zu,%d,%d,%d,%d,%d,%d\n",
                        static_cast<long long>(file.ids[k]), i, b.x, b.y, b.z, b.l, b.w, b.h);
      out.append(buf, n);
    }
  return WriteFileAtomically(path, out);
}

Status WriteFileAtomically(const std::string& path, const std::string& contents) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return IoError(path + ": cannot open for writing");
  const bool ok = std::fwrite(contents.data(), 1, contents.size(), f) == contents.size();
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) {
    std::remove(tmp.c_str());
    return IoError(path + ": write failed (disk full?)");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return IoError(path + ": cannot rename the temporary file into place");
  }
  return Status::Ok();
}

}  // namespace packtree
