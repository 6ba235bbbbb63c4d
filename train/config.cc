#include "train/config.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <type_traits>

#include "model/internal/config_json.h"

namespace packtree::train {

namespace {

using nlohmann::json;

// One table drives JSON in, JSON out and key=value overrides; the model's keys come first.
template <typename F>
void ForEachField(TrainConfig& c, F f) {
  model::ForEachModelConfigField(c, f);
  f("seed", c.seed);
  f("init_policy", c.init_policy);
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
  f("warm_heuristic", c.warm_heuristic);
  f("warm_updates", c.warm_updates);
  f("bc_coef", c.bc_coef);
  f("diffusion_coef", c.diffusion_coef);
  f("diffusion_target", c.diffusion_target);
  f("diffusion_condition", c.diffusion_condition);
  f("diffusion_join", c.diffusion_join);
  f("diffusion_hbar", c.diffusion_hbar);
  f("val_sequences", c.val_sequences);
  f("val_seed", c.val_seed);
  f("val_every", c.val_every);
  f("patience", c.patience);
  f("checkpoint_every", c.checkpoint_every);
  f("replay_every", c.replay_every);
  f("replay_max_transitions", c.replay_max_transitions);
  f("threads", c.threads);
  f("checksum_every", c.checksum_every);
  f("mpi_timeout_s", c.mpi_timeout_s);
}

using model::internal::FromJsonValue;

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
  PACKTREE_RETURN_IF_ERROR(model::ModelSpec::FromConfig(*this).status());
  if (!(diffusion_coef >= 0)) return bad("diffusion_coef", "must be >= 0");
  if (diffusion_target != "advantage" && diffusion_target != "taken")
    return bad("diffusion_target", "must be advantage or taken");
  if (diffusion_condition != "detached" && diffusion_condition != "joint")
    return bad("diffusion_condition", "must be detached or joint");
  if (diffusion_hbar != "rollout" && diffusion_hbar != "recompute")
    return bad("diffusion_hbar", "must be rollout or recompute");
  if (!(diffusion_join >= 0)) return bad("diffusion_join", "must be >= 0 (a share; > 1: never)");
  if (val_sequences <= 0) return bad("val_sequences", "must be positive");
  if (val_every <= 0) return bad("val_every", "must be positive");
  if (checkpoint_every <= 0) return bad("checkpoint_every", "must be positive");
  if (replay_every < 0 || replay_max_transitions < 0) return bad("replay_every", "must be >= 0");
  if (steps < 0 || minutes < 0) return bad("steps", "budget must be >= 0");
  if (checksum_every < 0) return bad("checksum_every", "must be >= 0 (0: never)");
  if (!(mpi_timeout_s > 0)) return bad("mpi_timeout_s", "must be positive (seconds)");
  StatusOr<Setting> resolved = ResolveSetting();
  if (!resolved.ok()) return resolved.status();
  if (resolved->scheme == CandidateScheme::kNone) {  // the diffusion-only arm (docs/diffusion.md)
    if (diffusion_samples <= 0)
      return bad("diffusion_samples",
                 "must be positive with scheme=none: every leaf is a proposal (the setting has "
                 "no scheme leaves)");
    if (warm_updates > 0 && bc_coef > 0)
      return bad("warm_updates",
                 "must be 0 with scheme=none: the warm start imitates a heuristic among the "
                 "scheme's leaves, and there are none");
  }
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
  TrainConfig c;
  PACKTREE_RETURN_IF_ERROR(model::internal::ParseConfigJson(
      text, origin, /*skip_unknown=*/false, &c, [&c](auto&& visit) { ForEachField(c, visit); }));
  return c;
}

StatusOr<TrainConfig> TrainConfig::FromFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError(path + ": cannot open for reading");
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJson(ss.str(), path);
}

model::ModelSpec ModelSpecOf(const TrainConfig& config) {
  StatusOr<model::ModelSpec> spec = model::ModelSpec::FromConfig(config);
  PACKTREE_CHECK_MSG(spec.ok(), "ModelSpecOf: the config must pass Validate() first");
  return *std::move(spec);
}

}  // namespace packtree::train
