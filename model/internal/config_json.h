// The one reader of training-config JSON (docs/training.md), shared by the model layer's
// ModelConfig::FromJson (a checkpoint's config_json, trainer keys skipped) and train's
// TrainConfig::FromJson / Apply (every key). Internal: included by .cc files only.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "core/setting.h"
#include "core/status.h"
#include "model/model_spec.h"

namespace packtree::model::internal {

// Converts `v` to the field's type; false when an integer field's value is out of its range (or
// not integral). nlohmann converts a double to an integer with a plain cast (undefined when out
// of range) and a signed to an unsigned one by wrapping, so integers are checked here first.
// Throws on a wrong type (std::invalid_argument or json::exception).
template <typename T>
bool FromJsonValue(const nlohmann::json& v, T& out) {
  if constexpr (std::is_integral_v<T>) {
    bool fits = false;
    if (v.is_number_unsigned()) {
      fits = v.template get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
    } else if (v.is_number_integer()) {  // negative (non-negative ones are unsigned above)
      if constexpr (std::is_signed_v<T>)
        fits = v.template get<int64_t>() >= std::numeric_limits<T>::min() &&
               v.template get<int64_t>() <= std::numeric_limits<T>::max();
    } else if (v.is_number_float()) {  // 2e6 is accepted for 2000000
      const double d = v.template get<double>();
      fits = std::isfinite(d) && d == std::floor(d) &&
             d >= static_cast<double>(std::numeric_limits<T>::min()) &&
             d < std::ldexp(1.0, std::numeric_limits<T>::digits);
    } else {
      // nlohmann would convert a boolean to 0 / 1; an integer field takes numbers only.
      throw std::invalid_argument("not a number");
    }
    if (!fits) return false;
    out = v.is_number_float() ? static_cast<T>(v.template get<double>()) : v.template get<T>();
  } else {
    out = v.template get<T>();
  }
  return true;
}

// Parses the JSON object `text` (from `origin`, named in every error) into `config`:
// for_each_field(visitor) must call visitor(key, field) for every field of the whole config
// (ModelConfig's fields through ForEachModelConfigField, then the caller's own). A key that no
// field has is an error unless skip_unknown (a reader of part of the config). Configs written
// before setting_definition existed that name a renamed preset are mapped (ModelConfig).
template <typename ForEachField>
Status ParseConfigJson(const std::string& text, const std::string& origin, bool skip_unknown,
                       ModelConfig* config, ForEachField for_each_field) {
  using nlohmann::json;
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return InvalidArgument(origin + ": invalid JSON at byte " + std::to_string(e.byte));
  } catch (const json::exception& e) {  // e.g. out_of_range 406: a number too large for a double
    return InvalidArgument(origin + ": invalid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) return InvalidArgument(origin + ": the config must be a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool found = false;
    Status st;
    for_each_field([&](const char* name, auto& field) {
      if (found || it.key() != name) return;
      found = true;
      try {
        if (!FromJsonValue(it.value(), field)) {
          st = InvalidArgument(origin + ": field '" + it.key() + "' is out of range (" +
                               it.value().dump() + ")");
          return;
        }
      } catch (const std::exception&) {
        st = InvalidArgument(origin + ": field '" + it.key() + "' has the wrong type");
      }
    });
    if (!found && !skip_unknown)
      return InvalidArgument(origin + ": unknown field '" + it.key() + "'");
    if (!st.ok()) return st;
  }
  // Configs written before setting_definition existed, on the presets renamed since.
  if (config->setting_definition.empty() && !RenamedPreset(config->setting).empty()) {
    config->setting_renamed_from = config->setting;
    config->setting = RenamedPreset(config->setting);
  }
  return Status::Ok();
}

}  // namespace packtree::model::internal
