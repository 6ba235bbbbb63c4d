#include "deploy/runtime/runtime.h"

#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "deploy/runtime/bundle.h"
#include "model/model_spec.h"
#include "model/network_policy.h"
#include "model/policy_model.h"

namespace packtree::deploy {
namespace {

// (snprintf: GCC 12 warns falsely (-Wrestrict) on a chain of std::string + with literals.)
std::string Describe(const Box3& b) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%d,%d,%d size %dx%dx%d)", b.x, b.y, b.z, b.l, b.w, b.h);
  return buf;
}

std::string Describe(const Size3& s) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%dx%dx%d", s.l, s.w, s.h);
  return buf;
}

std::string Describe(const std::optional<Placement>& p) {
  return p ? Describe(p->box) : std::string("no placement (container full)");
}

// The first tensor whose name or shape differs between the bundle and the network, or "".
std::string LayoutDifference(const Bundle& b, const model::PolicyModel& net) {
  const std::vector<std::string> names = net.ParamNames();
  const std::vector<int32_t> rows = net.ParamRows(), cols = net.ParamCols();
  const auto shape = [](int32_t r, int32_t c) {
    return std::to_string(r) + "x" + std::to_string(c);
  };
  for (size_t i = 0; i < names.size() && i < b.param_names.size(); ++i)
    if (names[i] != b.param_names[i] || rows[i] != b.param_rows[i] || cols[i] != b.param_cols[i])
      return "tensor " + std::to_string(i) + " is '" + b.param_names[i] + "' " +
             shape(b.param_rows[i], b.param_cols[i]) +
             " in the bundle, the network of model_json "
             "expects '" +
             names[i] + "' " + shape(rows[i], cols[i]);
  if (names.size() != b.param_names.size())
    return "the bundle has " + std::to_string(b.param_names.size()) +
           " tensors, the network of model_json " + std::to_string(names.size());
  return "";
}

}  // namespace

int OrientationOf(const Size3& item, const Size3& placed, int orientation_count) {
  for (int k = 0; k < orientation_count; ++k)
    if (Orient(item, k) == placed) return k;
  return -1;
}

Runtime::~Runtime() = default;

StatusOr<std::unique_ptr<Runtime>> Runtime::Open(const std::string& path) {
  const std::string where = "bundle " + path + ": ";
  std::unique_ptr<Runtime> rt(new Runtime());
  PACKTREE_ASSIGN_OR_RETURN(Bundle b, ReadBundle(path, &rt->info_.sha256));
  StatusOr<Setting> setting = SettingFromKeys(b.setting_name, b.setting_keys);
  if (!setting.ok()) return DataLoss(where + "setting_keys: " + setting.status().message());
  if (setting->Definition() != b.setting_definition)
    return DataLoss(where + "setting_keys define '" + setting->Definition() +
                    "', setting_definition records '" + b.setting_definition + "'");
  StatusOr<model::ModelConfig> config =
      model::ModelConfig::FromJson(b.model_json, where + "model_json");
  if (!config.ok()) return DataLoss(config.status().message());
  StatusOr<model::ModelSpec> spec = model::ModelSpec::FromConfig(*config);
  if (!spec.ok()) return DataLoss(where + "model_json: " + spec.status().message());
  rt->setting_ = std::make_unique<Setting>(*setting);
  {
    const model::PolicyModel probe(*spec, *rt->setting_, 1, false);
    const std::string difference = LayoutDifference(b, probe);
    if (!difference.empty()) return FailedPrecondition(where + "parameter layout: " + difference);
  }
  rt->info_.path = path;
  rt->info_.source = b.source;
  rt->info_.setting_name = b.setting_name;
  rt->info_.setting_definition = b.setting_definition;
  rt->info_.schema_version = kBundleSchemaVersion;
  rt->info_.has_proposer = spec->denoiser.has_value();
  rt->info_.proposals = b.proposals && spec->denoiser.has_value();
  rt->info_.golden_episodes = static_cast<int>(b.golden.size());
  auto params = std::make_shared<const std::vector<float>>(std::move(b.params));
  rt->policy_ = std::make_unique<model::NetworkPolicy>(*spec, *rt->setting_, std::move(params),
                                                       b.source, b.proposals);
  rt->env_ = std::make_unique<Environment>(*rt->setting_);
  rt->check_ = std::make_unique<CandidateSet>(1);
  PACKTREE_RETURN_IF_ERROR(rt->ReplayGolden(b));
  rt->env_->EndEpisode();  // no episode until Reset
  rt->running_ = false;
  rt->pending_.reset();
  return rt;
}

Status Runtime::ReplayGolden(const Bundle& b) {
  const std::string where = "bundle " + info_.path + ": golden episode ";
  for (size_t e = 0; e < b.golden.size(); ++e) {
    const GoldenEpisode& g = b.golden[e];
    Reset(g.seed);
    for (size_t i = 0; i < g.items.size(); ++i) {
      const std::string at = where + std::to_string(e) + ", item " + std::to_string(i) + ": ";
      StatusOr<std::optional<Placement>> d = Decide(g.items[i]);
      if (!d.ok()) return FailedPrecondition(at + d.status().message());
      std::optional<Placement> expected;
      if (i < g.placements.size()) expected = Placement{g.placements[i]};
      if (expected.has_value() != d->has_value() || (expected && expected->box != (*d)->box))
        return FailedPrecondition(at + "the bundle expects " + Describe(expected) +
                                  ", this runtime decides " + Describe(*d) +
                                  " (a changed bundle, or a build that decides differently)");
      ++info_.golden_decisions;
      if (!d->has_value()) break;
      Status st = Observe(**d);
      if (!st.ok()) return FailedPrecondition(at + st.message());
    }
  }
  return Status::Ok();
}

void Runtime::Reset(uint64_t seed) {
  env_->ResetOnline(seed);
  rng_ = Rng(seed, 1);  // core's RunEpisode: the policy's stream of episode `seed`
  running_ = true;
  pending_.reset();
}

StatusOr<std::optional<Placement>> Runtime::Decide(Item item) {
  if (!running_)
    return FailedPrecondition(
        "decide: no episode is running (reset starts a container, also after a full one)");
  if (pending_)
    return FailedPrecondition("decide: the decision for item " +
                              std::to_string(env_->item_index()) +
                              " waits for observe (the placement actually made)");
  if (std::isnan(item.density)) return InvalidArgument("decide: the item's density is NaN");
  if (item.density <= 0) item.density = setting_->items.density;
  Status arrived = env_->Arrive(item);
  if (env_->done()) running_ = false;  // no candidate: the container is full (or a capacity error)
  if (!arrived.ok()) return Status(arrived.code(), "decide: " + arrived.message());
  if (!running_) return std::optional<Placement>();
  const Decision d = policy_->Decide(*env_, rng_);
  if (d.none() && env_->EndWithoutLeaves()) {  // scheme none: no proposal was admitted
    running_ = false;
    return std::optional<Placement>();
  }
  Placement p;
  p.box = d.candidate >= 0 ? env_->candidates().placement(d.candidate) : d.placement;
  p.orientation = OrientationOf(item.size, p.box.size(), setting_->orientation_count);
  p.from_proposal = d.candidate < 0;  // NetworkPolicy returns a placement only for a proposal
  pending_ = Pending{d, p};
  return std::optional<Placement>(p);
}

Status Runtime::Observe(const Placement& made) {
  if (!pending_)
    return FailedPrecondition("observe: no decision waits for a placement (decide first)");
  const Item& item = env_->current_item();
  const Box3& p = made.box;
  const std::string what = "observe: placement " + Describe(p) + " of item " +
                           std::to_string(env_->item_index()) + " (" + Describe(item.size) + ")";
  if (made.orientation >= 0 && (made.orientation >= setting_->orientation_count ||
                                Orient(item.size, made.orientation) != p.size()))
    return InvalidArgument(what + ": orientation " + std::to_string(made.orientation) +
                           (made.orientation >= setting_->orientation_count
                                ? " is not allowed (the setting has " +
                                      std::to_string(setting_->orientation_count) + ")"
                                : " gives sides " + Describe(Orient(item.size, made.orientation))));
  const Decision& d = pending_->decision;
  const bool as_decided = p == pending_->placement.box;
  if (!as_decided) {  // another placement: the scheme's own test (AdmitPlacement) on an empty set
    check_->Clear();
    const AdmitResult r = AdmitPlacement(env_->state(), item, p, env_->workspace(),
                                         CandidateSource::kScheme, check_.get());
    if (r != AdmitResult::kAdmitted)
      return InvalidArgument(what + " fails the scheme's feasibility test: " + ToString(r));
  }
  // As decided: applied exactly as core's RunEpisode applies a decision.
  StatusOr<StepResult> step = as_decided && d.candidate >= 0 ? env_->ApplyDecision(d.candidate)
                                                             : env_->ApplyPlacement(p, true);
  if (!step.ok()) {
    if (env_->done()) {  // a capacity error ends the episode
      running_ = false;
      pending_.reset();
    }
    return Status(step.status().code(), "observe: " + step.status().message());
  }
  pending_.reset();
  return Status::Ok();
}

}  // namespace packtree::deploy
