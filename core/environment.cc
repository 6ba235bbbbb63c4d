#include "core/environment.h"

#include <string>

#include "core/stability.h"

namespace packtree {

Environment::Environment(const Setting& setting, Workspace* workspace)
    : state_(setting),
      owned_workspace_(workspace ? nullptr : std::make_unique<Workspace>(setting)),
      workspace_(workspace ? workspace : owned_workspace_.get()),
      candidates_(setting.capacity.max_leaves()) {
  items_.reserve(setting.items.sequence_length);
}

int64_t Environment::MemoryBytes() const {
  int64_t bytes = sizeof(*this) - sizeof(state_) + state_.MemoryBytes();
  const CandidateSet& c = candidates_;
  bytes += c.capacity * (7 * sizeof(int32_t) + sizeof(int8_t) + sizeof(uint8_t));
  bytes += static_cast<int64_t>(items_.capacity() * sizeof(Item));
  return bytes;
}

namespace {

std::string ItemString(int32_t index, const Item& it) {
  return "item " + std::to_string(index) + " (" + std::to_string(it.size.l) + "x" +
         std::to_string(it.size.w) + "x" + std::to_string(it.size.h) + ")";
}

// The per-item rule of ValidateSequenceForSetting, without building a sequence.
Status ValidateItem(const Setting& s, int32_t index, const Item& it) {
  if (it.size.l <= 0 || it.size.w <= 0 || it.size.h <= 0)
    return InvalidArgument(ItemString(index, it) + " has a non-positive side");
  if (!(it.density > 0.0f))
    return InvalidArgument(ItemString(index, it) + " has a non-positive density");
  for (int o = 0; o < s.orientation_count; ++o) {
    const Size3 d = Orient(it.size, o);
    if (d.l <= s.bin.l && d.w <= s.bin.w && d.h <= s.bin.h) return Status::Ok();
  }
  return InvalidArgument(ItemString(index, it) + " is larger than the bin " +
                         std::to_string(s.bin.l) + "x" + std::to_string(s.bin.w) + "x" +
                         std::to_string(s.bin.h) + " in every allowed orientation");
}

}  // namespace

void Environment::ResetOnline(uint64_t seed) {
  items_.clear();
  online_ = true;
  rng_.Seed(seed);
  state_.Reset();
  index_ = -1;
  current_ = Item{};
  return_ = 0.0;
  candidates_.Clear();
  phase_ = EnvPhase::kAwaitingItem;
}

Status Environment::Reset(const ItemSequence& items, uint64_t seed) {
  PACKTREE_RETURN_IF_ERROR(ValidateSequenceForSetting(setting(), items, -1));
  ResetOnline(seed);
  items_ = items;
  online_ = false;
  if (items_.empty()) {
    index_ = 0;
    phase_ = EnvPhase::kDone;
    return Status::Ok();
  }
  PACKTREE_RETURN_IF_ERROR(SetNextItemFromSequence());
  return GenerateSchemeCandidates();
}

Status Environment::SetNextItem(const Item& item) {
  if (!online_)
    return FailedPrecondition(
        "SetNextItem on a sequence episode (Reset with items feeds itself; use ResetOnline for "
        "an online episode)");
  if (phase_ == EnvPhase::kDone)
    return FailedPrecondition("SetNextItem on a finished episode (ResetOnline starts a new one)");
  if (phase_ != EnvPhase::kAwaitingItem)
    return FailedPrecondition("SetNextItem: " + ItemString(index_, current_) +
                              " was given and is not placed yet (step before the next item)");
  PACKTREE_RETURN_IF_ERROR(ValidateItem(setting(), index_ + 1, item));
  ++index_;
  current_ = item;
  phase_ = EnvPhase::kItemArrived;
  return Status::Ok();
}

Status Environment::SetNextItemFromSequence() {
  if (online_)
    return FailedPrecondition("SetNextItemFromSequence on an online episode (use SetNextItem)");
  if (phase_ != EnvPhase::kAwaitingItem)
    return FailedPrecondition(phase_ == EnvPhase::kDone
                                  ? "SetNextItemFromSequence on a finished episode"
                                  : "SetNextItemFromSequence: the current item is not placed yet");
  const int32_t next = index_ + 1;
  if (next >= static_cast<int32_t>(items_.size())) {
    phase_ = EnvPhase::kDone;  // exhausted; index_ keeps the last item valid
    return Status::Ok();
  }
  index_ = next;
  current_ = items_[next];
  phase_ = EnvPhase::kItemArrived;
  return Status::Ok();
}

Status Environment::GenerateSchemeCandidates() {
  if (phase_ != EnvPhase::kItemArrived)
    return FailedPrecondition(phase_ == EnvPhase::kDone
                                  ? "GenerateSchemeCandidates on a finished episode"
                                  : "GenerateSchemeCandidates: no item has arrived since the last "
                                    "decision, or its candidates are already generated");
  Status st = GenerateCandidates(state_, current_, *workspace_, rng_, &candidates_);
  if (!st.ok()) {
    phase_ = EnvPhase::kDone;
    return st;
  }
  // Without scheme leaves (scheme none) the item is shown with none: the end rule moves to after
  // the admission of explicit placements (EndWithoutLeaves).
  phase_ = candidates_.n == 0 && setting().scheme != CandidateScheme::kNone ? EnvPhase::kDone
                                                                            : EnvPhase::kShowing;
  return Status::Ok();
}

bool Environment::EndWithoutLeaves() {
  if (phase_ != EnvPhase::kShowing || candidates_.n > 0) return false;
  phase_ = EnvPhase::kDone;
  return true;
}

Status Environment::Arrive(const Item& item) {
  PACKTREE_RETURN_IF_ERROR(SetNextItem(item));
  return GenerateSchemeCandidates();
}

StatusOr<int32_t> Environment::AdmitCandidates(const Box3* placements, int32_t count,
                                               CandidateSource source, AdmitResult* results,
                                               bool dry_run) {
  if (phase_ != EnvPhase::kShowing)
    return FailedPrecondition(
        "AdmitCandidates: no item is shown with its scheme candidates (admit after "
        "GenerateSchemeCandidates / Arrive and before the decision)");
  int32_t admitted = 0;
  const int32_t n0 = candidates_.n, total0 = candidates_.feasible_total;
  for (int32_t k = 0; k < count; ++k) {
    const AdmitResult r =
        AdmitPlacement(state_, current_, placements[k], *workspace_, source, &candidates_);
    admitted += r == AdmitResult::kAdmitted;
    if (results) results[k] = r;
    if (dry_run) {  // the test only: the set stays as generated
      candidates_.n = n0;
      candidates_.feasible_total = total0;
    }
  }
  return admitted;
}

void Environment::EndEpisode() {
  candidates_.Clear();
  phase_ = EnvPhase::kDone;
}

Status Environment::CheckShowing(const char* what) const {
  if (phase_ == EnvPhase::kShowing) return Status::Ok();
  if (phase_ == EnvPhase::kDone) return OutOfRange(std::string(what) + " on a finished episode");
  return FailedPrecondition(std::string(what) +
                            (phase_ == EnvPhase::kAwaitingItem
                                 ? ": no item is shown (give the next item first)"
                                 : ": the item's candidates are not generated yet"));
}

StatusOr<StepResult> Environment::ApplyDecision(int32_t candidate) {
  PACKTREE_RETURN_IF_ERROR(CheckShowing("Step"));
  if (candidate < 0 || candidate >= candidates_.n)
    return OutOfRange("candidate " + std::to_string(candidate) + " out of range [0, " +
                      std::to_string(candidates_.n) + ")");
  return ApplyPlacement(candidates_.placement(candidate), /*require_stable=*/false);
}

StatusOr<StepResult> Environment::ApplyPlacement(const Box3& p, bool require_stable) {
  PACKTREE_RETURN_IF_ERROR(CheckShowing("StepPlacement"));
  const Item& item = current_;
  const Setting& st = setting();
  auto where = [&] {
    return "item " + std::to_string(index_) + " placement (" + std::to_string(p.x) + "," +
           std::to_string(p.y) + "," + std::to_string(p.z) + " size " + std::to_string(p.l) + "x" +
           std::to_string(p.w) + "x" + std::to_string(p.h) + ")";
  };
  if (!IsAllowedOrientation(item.size, p.size(), st.orientation_count))
    return InvalidArgument(where() + " is not the item " + std::to_string(item.size.l) + "x" +
                           std::to_string(item.size.w) + "x" + std::to_string(item.size.h) +
                           " in an allowed orientation");
  if (require_stable && InsideBin(p, st.bin) &&
      p.z == state_.LandingHeightReference(p.x, p.y, p.l, p.w) &&
      !IsStable(state_, p, item.density, *workspace_))
    return InvalidArgument(where() + " is unstable under " + ToString(st.stability));
  const int64_t waste =
      st.reward.beta != 0.0 && InsideBin(p, st.bin) ? state_.WastedVolumeBelow(p) : 0;
  Status placed = state_.Place(p, item.density, *workspace_);
  if (!placed.ok()) {
    if (placed.code() == StatusCode::kCapacityExceeded) phase_ = EnvPhase::kDone;
    return Status(placed.code(), where() + ": " + placed.message());
  }
  const double bin_volume = static_cast<double>(st.BinVolume());
  StepResult r;
  r.placement = p;
  r.reward = st.reward.alpha * static_cast<double>(p.Volume()) / bin_volume -
             st.reward.beta * static_cast<double>(waste) / bin_volume;
  return_ += r.reward;
  candidates_.Clear();
  phase_ = EnvPhase::kAwaitingItem;
  if (!online_ && index_ + 1 >= static_cast<int32_t>(items_.size())) phase_ = EnvPhase::kDone;
  r.done = done();
  return r;
}

Status Environment::FeedFromSequence(StatusOr<StepResult>& r) {
  if (!r.ok() || online_ || done()) return Status::Ok();
  PACKTREE_RETURN_IF_ERROR(SetNextItemFromSequence());
  PACKTREE_RETURN_IF_ERROR(GenerateSchemeCandidates());
  r->done = done();
  return Status::Ok();
}

StatusOr<StepResult> Environment::Step(int32_t candidate) {
  StatusOr<StepResult> r = ApplyDecision(candidate);
  PACKTREE_RETURN_IF_ERROR(FeedFromSequence(r));
  return r;
}

StatusOr<StepResult> Environment::StepPlacement(const Box3& p, bool require_stable) {
  StatusOr<StepResult> r = ApplyPlacement(p, require_stable);
  PACKTREE_RETURN_IF_ERROR(FeedFromSequence(r));
  return r;
}

}  // namespace packtree
