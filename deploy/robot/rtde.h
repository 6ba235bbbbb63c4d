// The RTDE wire format (protocol version 2), the subset packtree uses: a package is
// uint16 size (header included) + uint8 type + payload, big-endian. One codec for the client
// (links.h) and the fake controller, so the round trip is tested once.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace packtree::deploy::robot::rtde {

inline constexpr uint16_t kProtocolVersion = 2;

enum PackageType : uint8_t {
  kRequestProtocolVersion = 'V',  // uint16 version -> uint8 accepted
  kGetUrControlVersion = 'v',     // -> uint32 major, minor, bugfix, build
  kTextMessage = 'M',             // controller -> client; the client skips it
  kDataPackage = 'U',             // uint8 recipe id + the recipe's fields
  kSetupOutputs = 'O',            // double frequency + names "a,b" -> uint8 id + types "T1,T2"
  kSetupInputs = 'I',             // names -> uint8 id + types (the fake answers NOT_FOUND)
  kStart = 'S',                   // -> uint8 accepted
  kPause = 'P',                   // -> uint8 accepted
};

struct Package {
  uint8_t type = 0;
  std::string payload;
};

std::string Encode(uint8_t type, std::string_view payload);
// Removes one complete package from the front of `buffer` into `out` and returns true, or
// returns false when the buffer holds only part of one; a size below 3 is DataLoss.
StatusOr<bool> TakePackage(std::string& buffer, Package* out);

enum class FieldType {
  kBool,
  kUint8,
  kUint32,
  kUint64,
  kInt32,
  kDouble,
  kVector3d,
  kVector6d,
  kVector6Int32,
  kVector6Uint32
};
// "VECTOR6D" -> kVector6d, ...; NotFound for "NOT_FOUND" and unknown names.
StatusOr<FieldType> ParseFieldType(const std::string& name);
const char* ToString(FieldType type);
int ValueCount(FieldType type);  // 1, 3 or 6

// An output recipe: the controller's id and the fields in order.
struct Recipe {
  uint8_t id = 0;
  std::vector<std::string> names;
  std::vector<FieldType> types;  // (names.size())
};

// One data package's values: values[i][0 .. ValueCount(types[i])) (integers held exactly as
// doubles; UINT64 exact below 2^53).
struct DataPackage {
  uint8_t recipe_id = 0;
  std::vector<std::array<double, 6>> values;
};

// Payloads (without the header) of each request and reply, and their parsers.
std::string ProtocolVersionRequest(uint16_t version);
StatusOr<uint16_t> ParseProtocolVersionRequest(std::string_view payload);
std::string AcceptedReply(bool accepted);
StatusOr<bool> ParseAcceptedReply(std::string_view payload);
std::string SetupOutputsRequest(double frequency, const std::vector<std::string>& names);
struct SetupOutputs {
  double frequency = 0;
  std::vector<std::string> names;
};
StatusOr<SetupOutputs> ParseSetupOutputsRequest(std::string_view payload);
// `types` are type names or "NOT_FOUND".
std::string SetupOutputsReply(uint8_t recipe_id, const std::vector<std::string>& types);
// The recipe for `names`; NotFound naming the first variable the controller does not have.
StatusOr<Recipe> ParseSetupOutputsReply(std::string_view payload,
                                        const std::vector<std::string>& names);
std::string EncodeData(const Recipe& recipe, const DataPackage& data);
StatusOr<DataPackage> DecodeData(const Recipe& recipe, std::string_view payload);

}  // namespace packtree::deploy::robot::rtde
