#include "train/config.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace packtree::train {

namespace {

using nlohmann::json;

// One table drives JSON in, JSON out and key=value overrides.
template <typename F>
void ForEachField(TrainConfig& c, F f) {
  f("setting", c.setting);
  f("overrides", c.setting_overrides);
  f("setting_definition", c.setting_definition);
  f("seed", c.seed);
  f("steps", c.steps);
  f("minutes", c.minutes);
  f("num_envs", c.num_envs);
  f("horizon", c.horizon);
  f("algorithm", c.algorithm);
  f("epochs", c.epochs);
  f("minibatch", c.minibatch);
  f("learning_rate", c.learning_rate);
  f("lr_decay_begin", c.lr_decay_begin);
  f("lr_decay_end", c.lr_decay_end);
  f("lr_final_fraction", c.lr_final_fraction);
  f("gamma", c.gamma);
  f("gae_lambda", c.gae_lambda);
  f("clip", c.clip);
  f("value_clip", c.value_clip);
  f("entropy_coef", c.entropy_coef);
  f("value_coef", c.value_coef);
  f("max_grad_norm", c.max_grad_norm);
  f("encoder", c.encoder);
  f("lambda", c.lambda);
  f("dim", c.dim);
  f("embed_hidden", c.embed_hidden);
  f("ff_hidden", c.ff_hidden);
  f("value_hidden", c.value_hidden);
  f("warm_heuristic", c.warm_heuristic);
  f("warm_updates", c.warm_updates);
  f("bc_coef", c.bc_coef);
  f("val_sequences", c.val_sequences);
  f("val_seed", c.val_seed);
  f("val_every", c.val_every);
  f("patience", c.patience);
  f("checkpoint_every", c.checkpoint_every);
  f("replay_every", c.replay_every);
  f("replay_max_transitions", c.replay_max_transitions);
  f("threads", c.threads);
}

// Converts `v` to the field's type; false when an integer field's value is out of its range (or
// not integral). nlohmann converts a double to an integer with a plain cast (undefined when out
// of range) and a signed to an unsigned one by wrapping, so integers are checked here first.
// Throws on a wrong type (std::invalid_argument or json::exception).
template <typename T>
bool FromJsonValue(const json& v, T& out) {
  if constexpr (std::is_integral_v<T>) {
    bool fits = false;
    if (v.is_number_unsigned()) {
      fits = v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
    } else if (v.is_number_integer()) {  // negative (non-negative ones are unsigned above)
      if constexpr (std::is_signed_v<T>)
        fits = v.get<int64_t>() >= std::numeric_limits<T>::min() &&
               v.get<int64_t>() <= std::numeric_limits<T>::max();
    } else if (v.is_number_float()) {  // 2e6 is accepted for 2000000
      const double d = v.get<double>();
      fits = std::isfinite(d) && d == std::floor(d) &&
             d >= static_cast<double>(std::numeric_limits<T>::min()) &&
             d < std::ldexp(1.0, std::numeric_limits<T>::digits);
    } else {
      // nlohmann would convert a boolean to 0 / 1; an integer field takes numbers only.
      throw std::invalid_argument("not a number");
    }
    if (!fits) return false;
    out = v.is_number_float() ? static_cast<T>(v.get<double>()) : v.get<T>();
  } else {
    out = v.get<T>();
  }
  return true;
}

template <typename T>
Status ParseValue(const std::string& key, const std::string& text, T& out) {
  try {
    if constexpr (std::is_same_v<T, std::string>) {
      out = text;
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      out.push_back(text);  // --set overrides=k=v appends
    } else {
      if (!FromJsonValue(json::parse(text), out))
        return InvalidArgument("config key '" + key + "': " + text + " is out of range");
    }
  } catch (const std::exception&) {
    return InvalidArgument("config key '" + key + "': cannot parse '" + text + "'");
  }
  return Status::Ok();
}

}  // namespace

Status TrainConfig::Apply(const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    return InvalidArgument("override '" + kv + "' must have the form key=value");
  const std::string key = kv.substr(0, eq), value = kv.substr(eq + 1);
  if (key.rfind("setting.", 0) == 0) {
    setting_overrides.push_back(key.substr(8) + "=" + value);
    return Status::Ok();
  }
  Status st = InvalidArgument("config: unknown key '" + key + "' (see docs/training.md)");
  bool found = false;
  ForEachField(*this, [&](const char* name, auto& field) {
    if (found || key != name) return;
    found = true;
    st = ParseValue(key, value, field);
  });
  return st;
}

Status TrainConfig::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    return InvalidArgument("config field '" + field + "' " + why);
  };
  if (num_envs <= 0) return bad("num_envs", "must be positive");
  if (horizon <= 0) return bad("horizon", "must be positive");
  if (epochs <= 0) return bad("epochs", "must be positive");
  if (minibatch <= 0) return bad("minibatch", "must be positive");
  if (!(learning_rate > 0)) return bad("learning_rate", "must be positive");
  if (lr_decay_begin < 0 || lr_decay_end < 0) return bad("lr_decay_begin", "must be >= 0");
  if (lr_decay_end > 0 && lr_decay_end <= lr_decay_begin)
    return bad("lr_decay_end", "must be greater than lr_decay_begin (or 0: no decay)");
  if (!(lr_final_fraction >= 0 && lr_final_fraction <= 1))
    return bad("lr_final_fraction", "must be in [0, 1]");
  if (gamma < 0 || gamma > 1) return bad("gamma", "must be in [0, 1]");
  if (gae_lambda < 0 || gae_lambda > 1) return bad("gae_lambda", "must be in [0, 1]");
  if (algorithm != "ppo" && algorithm != "a2c") return bad("algorithm", "must be ppo or a2c");
  if (encoder != "sw-gan" && encoder != "gat" && encoder != "reference")
    return bad("encoder", "must be sw-gan, gat or reference");
  if (dim <= 0 || embed_hidden <= 0 || ff_hidden <= 0 || value_hidden <= 0)
    return bad("dim", "network sizes must be positive");
  if (val_sequences <= 0) return bad("val_sequences", "must be positive");
  if (val_every <= 0) return bad("val_every", "must be positive");
  if (checkpoint_every <= 0) return bad("checkpoint_every", "must be positive");
  if (replay_every < 0 || replay_max_transitions < 0) return bad("replay_every", "must be >= 0");
  if (steps < 0 || minutes < 0) return bad("steps", "budget must be >= 0");
  StatusOr<Setting> resolved = ResolveSetting();
  if (!resolved.ok()) return resolved.status();
  if (!setting_definition.empty() && setting_definition != resolved->Definition())
    return bad("setting_definition",
               "'" + setting_definition + "' does not match what " + setting +
                   " resolves to now ('" + resolved->Definition() +
                   "'): the preset changed since this config was written (docs/settings.md); "
                   "remove the field to train on the present definition");
  return Status::Ok();
}

double TrainConfig::LearningRateAt(int64_t env_steps) const {
  if (lr_decay_end <= 0 || env_steps <= lr_decay_begin) return learning_rate;
  if (env_steps >= lr_decay_end) return learning_rate * lr_final_fraction;
  const double t = static_cast<double>(env_steps - lr_decay_begin) /
                   static_cast<double>(lr_decay_end - lr_decay_begin);
  return learning_rate * (1.0 - t * (1.0 - lr_final_fraction));
}

std::string TrainConfig::ToJson() const {
  json j;
  TrainConfig copy = *this;
  if (copy.setting_definition.empty()) {
    StatusOr<Setting> resolved = ResolveSetting();
    if (resolved.ok()) copy.setting_definition = resolved->Definition();
  }
  ForEachField(copy, [&](const char* name, auto& field) { j[name] = field; });
  return j.dump(2);
}

StatusOr<TrainConfig> TrainConfig::FromJson(const std::string& text, const std::string& origin) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return InvalidArgument(origin + ": invalid JSON at byte " + std::to_string(e.byte));
  } catch (const json::exception& e) {  // e.g. out_of_range 406: a number too large for a double
    return InvalidArgument(origin + ": invalid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) return InvalidArgument(origin + ": the config must be a JSON object");
  TrainConfig c;
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool found = false;
    Status st;
    ForEachField(c, [&](const char* name, auto& field) {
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
    if (!found) return InvalidArgument(origin + ": unknown field '" + it.key() + "'");
    if (!st.ok()) return st;
  }
  // Configs written before setting_definition existed, on the presets renamed since.
  if (c.setting_definition.empty() && !RenamedPreset(c.setting).empty()) {
    c.setting_renamed_from = c.setting;
    c.setting = RenamedPreset(c.setting);
  }
  return c;
}

StatusOr<TrainConfig> TrainConfig::FromFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError(path + ": cannot open for reading");
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJson(ss.str(), path);
}

StatusOr<Setting> TrainConfig::ResolveSetting() const {
  return packtree::ResolveSetting(setting, setting_overrides);
}

}  // namespace packtree::train
