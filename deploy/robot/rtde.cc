#include "deploy/robot/rtde.h"

#include <bit>
#include <cstring>

namespace packtree::deploy::robot::rtde {
namespace {

void PutU8(std::string& s, uint8_t v) { s.push_back(static_cast<char>(v)); }
void PutBig(std::string& s, uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) PutU8(s, static_cast<uint8_t>(v >> (8 * i)));
}
void PutDouble(std::string& s, double v) { PutBig(s, std::bit_cast<uint64_t>(v), 8); }

// Reads big-endian values from a payload; every read checks the remaining length.
class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  bool Big(int bytes, uint64_t* v) {
    if (data_.size() - pos_ < static_cast<size_t>(bytes)) return false;
    *v = 0;
    for (int i = 0; i < bytes; ++i) *v = (*v << 8) | static_cast<uint8_t>(data_[pos_++]);
    return true;
  }
  std::string_view Rest() {
    std::string_view r = data_.substr(pos_);
    pos_ = data_.size();
    return r;
  }
  bool AtEnd() const { return pos_ == data_.size(); }

 private:
  std::string_view data_;
  size_t pos_ = 0;
};

std::vector<std::string> SplitCommas(std::string_view s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    const size_t end = std::min(s.find(',', start), s.size());
    out.emplace_back(s.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

std::string JoinCommas(const std::vector<std::string>& parts) {
  std::string s;
  for (size_t i = 0; i < parts.size(); ++i) s += (i ? "," : "") + parts[i];
  return s;
}

struct TypeInfo {
  FieldType type;
  const char* name;
  int count;  // values
  int bytes;  // per value
  bool is_signed, is_double;
};
constexpr TypeInfo kTypes[] = {
    {FieldType::kBool, "BOOL", 1, 1, false, false},
    {FieldType::kUint8, "UINT8", 1, 1, false, false},
    {FieldType::kUint32, "UINT32", 1, 4, false, false},
    {FieldType::kUint64, "UINT64", 1, 8, false, false},
    {FieldType::kInt32, "INT32", 1, 4, true, false},
    {FieldType::kDouble, "DOUBLE", 1, 8, false, true},
    {FieldType::kVector3d, "VECTOR3D", 3, 8, false, true},
    {FieldType::kVector6d, "VECTOR6D", 6, 8, false, true},
    {FieldType::kVector6Int32, "VECTOR6INT32", 6, 4, true, false},
    {FieldType::kVector6Uint32, "VECTOR6UINT32", 6, 4, false, false},
};
const TypeInfo& Info(FieldType t) { return kTypes[static_cast<int>(t)]; }

Status Short(const char* what) { return DataLoss(std::string("RTDE: short ") + what); }

}  // namespace

std::string Encode(uint8_t type, std::string_view payload) {
  std::string s;
  PutBig(s, payload.size() + 3, 2);
  PutU8(s, type);
  s.append(payload);
  return s;
}

StatusOr<bool> TakePackage(std::string& buffer, Package* out) {
  if (buffer.size() < 3) return false;
  const size_t size =
      (size_t{static_cast<uint8_t>(buffer[0])} << 8) | static_cast<uint8_t>(buffer[1]);
  if (size < 3) return DataLoss("RTDE: package size " + std::to_string(size) + " < 3");
  if (buffer.size() < size) return false;
  out->type = static_cast<uint8_t>(buffer[2]);
  out->payload.assign(buffer, 3, size - 3);
  buffer.erase(0, size);
  return true;
}

StatusOr<FieldType> ParseFieldType(const std::string& name) {
  for (const auto& t : kTypes)
    if (name == t.name) return t.type;
  return NotFound("RTDE: unknown type '" + name + "'");
}
const char* ToString(FieldType type) { return Info(type).name; }
int ValueCount(FieldType type) { return Info(type).count; }

std::string ProtocolVersionRequest(uint16_t version) {
  std::string s;
  PutBig(s, version, 2);
  return s;
}

StatusOr<uint16_t> ParseProtocolVersionRequest(std::string_view payload) {
  Reader r(payload);
  uint64_t v;
  if (!r.Big(2, &v) || !r.AtEnd()) return Short("protocol version request");
  return static_cast<uint16_t>(v);
}

std::string AcceptedReply(bool accepted) { return std::string(1, accepted ? 1 : 0); }

StatusOr<bool> ParseAcceptedReply(std::string_view payload) {
  Reader r(payload);
  uint64_t v;
  if (!r.Big(1, &v) || !r.AtEnd()) return Short("accepted reply");
  return v != 0;
}

std::string SetupOutputsRequest(double frequency, const std::vector<std::string>& names) {
  std::string s;
  PutDouble(s, frequency);
  s += JoinCommas(names);
  return s;
}

StatusOr<SetupOutputs> ParseSetupOutputsRequest(std::string_view payload) {
  Reader r(payload);
  uint64_t bits;
  if (!r.Big(8, &bits)) return Short("output setup");
  SetupOutputs out;
  out.frequency = std::bit_cast<double>(bits);
  out.names = SplitCommas(r.Rest());
  return out;
}

std::string SetupOutputsReply(uint8_t recipe_id, const std::vector<std::string>& types) {
  std::string s;
  PutU8(s, recipe_id);
  s += JoinCommas(types);
  return s;
}

StatusOr<Recipe> ParseSetupOutputsReply(std::string_view payload,
                                        const std::vector<std::string>& names) {
  Reader r(payload);
  uint64_t id;
  if (!r.Big(1, &id)) return Short("output setup reply");
  const std::vector<std::string> types = SplitCommas(r.Rest());
  if (types.size() != names.size())
    return DataLoss("RTDE: output setup reply has " + std::to_string(types.size()) + " types for " +
                    std::to_string(names.size()) + " variables");
  Recipe recipe;
  recipe.id = static_cast<uint8_t>(id);
  recipe.names = names;
  for (size_t i = 0; i < types.size(); ++i) {
    StatusOr<FieldType> t = ParseFieldType(types[i]);
    if (!t.ok()) return NotFound("RTDE: the controller has no output '" + names[i] + "'");
    recipe.types.push_back(*t);
  }
  return recipe;
}

std::string EncodeData(const Recipe& recipe, const DataPackage& data) {
  PACKTREE_CHECK(data.values.size() == recipe.types.size());
  std::string s;
  PutU8(s, recipe.id);
  for (size_t i = 0; i < recipe.types.size(); ++i) {
    const TypeInfo& t = Info(recipe.types[i]);
    for (int k = 0; k < t.count; ++k) {
      const double v = data.values[i][k];
      if (t.is_double) {
        PutDouble(s, v);
      } else if (t.is_signed) {
        PutBig(s, static_cast<uint32_t>(static_cast<int32_t>(v)), t.bytes);
      } else {
        PutBig(s, static_cast<uint64_t>(v), t.bytes);
      }
    }
  }
  return s;
}

StatusOr<DataPackage> DecodeData(const Recipe& recipe, std::string_view payload) {
  Reader r(payload);
  uint64_t id;
  if (!r.Big(1, &id)) return Short("data package");
  DataPackage data;
  data.recipe_id = static_cast<uint8_t>(id);
  if (data.recipe_id != recipe.id)
    return DataLoss("RTDE: data package for recipe " + std::to_string(id) + ", expected " +
                    std::to_string(recipe.id));
  for (FieldType type : recipe.types) {
    const TypeInfo& t = Info(type);
    std::array<double, 6> v{};
    for (int k = 0; k < t.count; ++k) {
      uint64_t raw;
      if (!r.Big(t.bytes, &raw)) return Short("data package");
      if (t.is_double) {
        v[k] = std::bit_cast<double>(raw);
      } else if (t.is_signed) {
        v[k] = static_cast<int32_t>(static_cast<uint32_t>(raw));
      } else {
        v[k] = static_cast<double>(raw);
      }
    }
    data.values.push_back(v);
  }
  if (!r.AtEnd()) return DataLoss("RTDE: data package longer than its recipe");
  return data;
}

}  // namespace packtree::deploy::robot::rtde
