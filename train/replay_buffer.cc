#include "train/replay_buffer.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>

namespace packtree::train {

namespace {

// Sizes a column to n zeroed elements, asking Linux for transparent huge pages first (before the
// zeros touch the pages): Gather reads 16 columns at random transitions, and with 4 KiB pages
// nearly every one of those reads is a TLB miss (the buffer is 100+ MB).
template <class T>
void AllocateColumn(std::vector<T>* v, int64_t n) {
  v->reserve(static_cast<size_t>(n));  // allocates; the pages are not touched yet
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kHuge = uintptr_t{2} << 20;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(v->data()) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(v->data() + n)) & ~(kHuge - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // a hint
#endif
  v->resize(static_cast<size_t>(n));
}

}  // namespace

ReplayBuffer::ReplayBuffer(const Size3& bin, const ReplayCapacity& cap) : bin_(bin), cap_(cap) {
  const int64_t t = cap.transitions;
  AllocateColumn(&episode_id_, t);
  for (auto* v : {&step_, &action_, &heuristic_action_, &num_boxes_, &num_cands_})
    AllocateColumn(v, t);
  for (auto* v : {&reward_, &value_, &log_prob_}) AllocateColumn(v, t);
  AllocateColumn(&done_, t);
  AllocateColumn(&placement_, t);
  AllocateColumn(&item_, t);
  for (auto* v : {&box_begin_, &cand_begin_, &block_begin_}) AllocateColumn(v, t);
  // StateBlock::Bytes(k, m) <= kBoxBytes k + (kCandBytes + 2) m + 3 for every transition.
  AllocateColumn(&arena_, StateBlock::kBoxBytes * cap.boxes +
                              (StateBlock::kCandBytes + 2) * cap.candidates + 3 * t);
}

void ReplayBuffer::Clear() {
  n_ = nb_ = nc_ = arena_used_ = 0;
  episodes_.clear();
}

Status ReplayBuffer::PrepareAppend(const rollout::EnvBatch& batch, const int32_t* actions,
                                   const float* values, const float* log_probs,
                                   const int32_t* heuristic_actions) {
  const int32_t n = batch.size();
  AppendJob& j = job_;
  // Row offsets of every slot. The batch's observation, written by its last Reset / Step, already
  // holds them (a prefix sum over the slots' box and candidate counts); otherwise one serial pass.
  const model::BatchObservation& obs = batch.observation();
  const bool have_layout = batch.options().write_observations && obs.num_states == n;
  j.box_off = obs.box_offsets.data();
  j.cand_off = obs.cand_offsets.data();
  if (!have_layout) {
    j.own_box_off.resize(n + 1);
    j.own_cand_off.resize(n + 1);
    int32_t nb = 0, nc = 0;
    for (int32_t b = 0; b < n; ++b) {
      j.own_box_off[b] = nb;
      j.own_cand_off[b] = nc;
      nb += batch.env(b).num_packed();
      nc += batch.env(b).candidates().n;
    }
    j.own_box_off[n] = nb;
    j.own_cand_off[n] = nc;
    j.box_off = j.own_box_off.data();
    j.cand_off = j.own_cand_off.data();
  }
  const int64_t need_boxes = j.box_off[n], need_cands = j.cand_off[n];
  if (n_ + n > cap_.transitions || nb_ + need_boxes > cap_.boxes ||
      nc_ + need_cands > cap_.candidates)
    return CapacityExceeded("replay buffer full (" + std::to_string(n_) + " transitions of " +
                            std::to_string(cap_.transitions) + "); raise replay.capacity");
  // Slot b's block starts after the blocks of slots 0..b-1, whose sizes follow from the row
  // offsets (StateBlock::Bytes) but for each slot's padded byte columns (pad_before[b]: those
  // of the slots before b, one serial pass).
  j.pad_before.resize(n + 1);
  j.pad_before[0] = 0;
  for (int32_t b = 0; b < n; ++b)
    j.pad_before[b + 1] =
        j.pad_before[b] + StateBlock::ByteColumnBytes(j.cand_off[b + 1] - j.cand_off[b]);
  const int64_t need_bytes =
      StateBlock::kBoxBytes * need_boxes + StateBlock::kCandBytes * need_cands + j.pad_before[n];
  PACKTREE_CHECK(arena_used_ + need_bytes <= static_cast<int64_t>(arena_.size()));
  j.first = n_;
  j.box0 = nb_;
  j.cand0 = nc_;
  j.arena0 = arena_used_;
  j.batch = &batch;
  j.actions = actions;
  j.values = values;
  j.log_probs = log_probs;
  j.heuristic_actions = heuristic_actions;
  n_ += n;
  nb_ += need_boxes;
  nc_ += need_cands;
  arena_used_ += need_bytes;
  return Status::Ok();
}

void ReplayBuffer::WriteSlot(const Environment& env, int32_t b) {
  const AppendJob& j = job_;
  const model::StateView v = model::View(env);
  const int64_t t = j.first + b;
  PACKTREE_CHECK(v.num_boxes == j.box_off[b + 1] - j.box_off[b] &&
                 v.num_candidates == j.cand_off[b + 1] - j.cand_off[b]);
  episode_id_[t] = j.batch->episode_id(b);
  step_[t] = env.item_index();
  const int32_t a = j.actions[b];
  action_[t] = a;
  heuristic_action_[t] = j.heuristic_actions ? j.heuristic_actions[b] : -1;
  value_[t] = j.values ? j.values[b] : 0.0f;
  log_prob_[t] = j.log_probs ? j.log_probs[b] : 0.0f;
  reward_[t] = 0.0f;
  done_[t] = 0;
  // An action out of range fails the step (EnvBatch::Step's status); store no placement for it.
  placement_[t] = a >= 0 && a < v.num_candidates ? Box3{v.cand_x[a], v.cand_y[a], v.cand_z[a],
                                                        v.cand_l[a], v.cand_w[a], v.cand_h[a]}
                                                 : Box3{};
  item_[t] = v.item;
  num_boxes_[t] = v.num_boxes;
  num_cands_[t] = v.num_candidates;
  box_begin_[t] = j.box0 + j.box_off[b];
  cand_begin_[t] = j.cand0 + j.cand_off[b];
  const int64_t block = j.arena0 + StateBlock::kBoxBytes * j.box_off[b] +
                        StateBlock::kCandBytes * j.cand_off[b] + j.pad_before[b];
  block_begin_[t] = block;
  StateBlock::Write(v, arena_.data() + block);
}

StatusOr<int64_t> ReplayBuffer::AppendFromBatch(const rollout::EnvBatch& batch,
                                                const int32_t* actions, const float* values,
                                                const float* log_probs,
                                                const int32_t* heuristic_actions) {
  PACKTREE_RETURN_IF_ERROR(PrepareAppend(batch, actions, values, log_probs, heuristic_actions));
  // Every slot's rows in parallel: one pass, disjoint destinations.
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, batch.size(), 64),
                    [&](const tbb::blocked_range<int32_t>& r) {
                      for (int32_t b = r.begin(); b < r.end(); ++b) WriteSlot(batch.env(b), b);
                    });
  return job_.first;
}

StatusOr<int64_t> ReplayBuffer::AppendAndStep(rollout::EnvBatch& batch, const int32_t* actions,
                                              const float* values, const float* log_probs,
                                              const int32_t* heuristic_actions) {
  PACKTREE_RETURN_IF_ERROR(PrepareAppend(batch, actions, values, log_probs, heuristic_actions));
  struct Visitor final : rollout::SlotVisitor {
    ReplayBuffer* buffer;
    void BeforeStep(const Environment& env, int32_t slot) override { buffer->WriteSlot(env, slot); }
  } visitor;
  visitor.buffer = this;
  const int64_t first = job_.first;
  if (Status st = batch.Step(actions, &visitor); !st.ok()) {
    n_ = job_.first;  // the failed step's transitions are not kept: back to before PrepareAppend
    nb_ = job_.box0;
    nc_ = job_.cand0;
    arena_used_ = job_.arena0;
    return st;
  }
  SetOutcomes(first, batch.size(), batch.rewards(), batch.dones());
  return first;
}

void ReplayBuffer::SetOutcomes(int64_t first, int32_t count, const float* rewards,
                               const uint8_t* dones) {
  PACKTREE_CHECK(first >= 0 && first + count <= n_);
  std::copy_n(rewards, count, reward_.begin() + first);
  std::copy_n(dones, count, done_.begin() + first);
}

namespace {
template <class T>
unsigned char* Put(unsigned char* p, const T* src, int32_t count) {
  std::memcpy(p, src, static_cast<size_t>(count) * sizeof(T));
  return p + static_cast<size_t>(count) * sizeof(T);
}
}  // namespace

void StateBlock::Write(const model::StateView& v, unsigned char* p) {
  const int32_t k = v.num_boxes, m = v.num_candidates;
  for (const int32_t* c : {v.box_x, v.box_y, v.box_z, v.box_l, v.box_w, v.box_h}) p = Put(p, c, k);
  p = Put(p, v.box_density, k);
  for (const int32_t* c : {v.cand_x, v.cand_y, v.cand_z, v.cand_l, v.cand_w, v.cand_h})
    p = Put(p, c, m);
  p = Put(p, v.cand_support, m);
  p = Put(p, v.cand_gap, m);
  p = Put(p, v.cand_orientation, m);
  if (v.cand_source) {
    p = Put(p, v.cand_source, m);
  } else {  // a view without the column: every candidate from the scheme
    std::memset(p, static_cast<int>(CandidateSource::kScheme), static_cast<size_t>(m));
    p += m;
  }
  std::memset(p, 0,
              static_cast<size_t>(ByteColumnBytes(m) - 2 * m));  // padding: always the same bytes
}

model::StateView StateBlock::View(const unsigned char* p, int32_t k, int32_t m, const Item& item) {
  model::StateView v;
  // The block was written by memcpy into the byte arena, which creates the int32 and float
  // objects there (C++20 implicit object creation); every column starts 4-byte aligned.
  const auto* i32 = reinterpret_cast<const int32_t*>(p);
  v.num_boxes = k;
  v.box_x = i32;
  v.box_y = i32 + k;
  v.box_z = i32 + 2 * k;
  v.box_l = i32 + 3 * k;
  v.box_w = i32 + 4 * k;
  v.box_h = i32 + 5 * k;
  v.box_density = reinterpret_cast<const float*>(i32 + 6 * k);
  const int32_t* c = i32 + 7 * k;
  v.num_candidates = m;
  v.cand_x = c;
  v.cand_y = c + m;
  v.cand_z = c + 2 * m;
  v.cand_l = c + 3 * m;
  v.cand_w = c + 4 * m;
  v.cand_h = c + 5 * m;
  v.cand_support = reinterpret_cast<const float*>(c + 6 * m);
  v.cand_gap = reinterpret_cast<const float*>(c + 7 * m);
  v.cand_orientation = reinterpret_cast<const int8_t*>(c + 8 * m);
  v.cand_source = reinterpret_cast<const uint8_t*>(c + 8 * m) + m;
  v.item = item;
  return v;
}

model::StateView ReplayBuffer::View(int64_t t) const {
  return StateBlock::View(arena_.data() + block_begin_[t], num_boxes_[t], num_cands_[t], item_[t]);
}

model::StateView ReplayBuffer::GatherView(int64_t t, bool scheme_leaves_only) const {
  model::StateView v = View(t);
  if (scheme_leaves_only) {
    int32_t m = 0;
    while (m < v.num_candidates &&
           v.cand_source[m] == static_cast<uint8_t>(CandidateSource::kScheme))
      ++m;
    v.num_candidates = m;
  }
  return v;
}

void ReplayBuffer::LayoutGather(const int64_t* indices, int32_t n, model::BatchObservation* out,
                                bool scheme_leaves_only) const {
  thread_local std::vector<int32_t> nb, nc;  // per-thread scratch, grown once
  nb.resize(n);
  nc.resize(n);
  for (int32_t i = 0; i < n; ++i) {
    nb[i] = num_boxes_[indices[i]];
    nc[i] =
        scheme_leaves_only ? GatherView(indices[i], true).num_candidates : num_cands_[indices[i]];
  }
  model::LayoutObservation(n, nb.data(), nc.data(), out);
}

void ReplayBuffer::GatherReference(const int64_t* indices, int32_t n, model::BatchObservation* out,
                                   bool scheme_leaves_only) const {
  LayoutGather(indices, n, out, scheme_leaves_only);
  for (int32_t i = 0; i < n; ++i)
    model::WriteStateRows(bin_, i, GatherView(indices[i], scheme_leaves_only), out);
}

namespace {
// States per oneTBB task when Gather splits a minibatch (about 30 us of work each).
constexpr int32_t kGatherGrain = 32;
}  // namespace

void ReplayBuffer::Gather(const int64_t* indices, int32_t n, model::BatchObservation* out,
                          bool scheme_leaves_only) const {
  if (n < 2 * kGatherGrain) return GatherReference(indices, n, out, scheme_leaves_only);
  LayoutGather(indices, n, out, scheme_leaves_only);
  // Every state's rows go to its own offsets, so any split over threads writes the same bytes.
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, n, kGatherGrain), [&](const tbb::blocked_range<int32_t>& r) {
        for (int32_t i = r.begin(); i < r.end(); ++i)
          model::WriteStateRows(bin_, i, GatherView(indices[i], scheme_leaves_only), out);
      });
}

std::vector<std::vector<int64_t>> ReplayBuffer::ShuffledMinibatches(int32_t minibatch,
                                                                    Rng& rng) const {
  PACKTREE_CHECK(minibatch > 0);
  std::vector<int64_t> order(n_);
  for (int64_t i = 0; i < n_; ++i) order[i] = i;
  for (int64_t i = n_ - 1; i > 0; --i) std::swap(order[i], order[rng.Below(i + 1)]);
  std::vector<std::vector<int64_t>> out;
  for (int64_t i = 0; i < n_; i += minibatch)
    out.emplace_back(order.begin() + i, order.begin() + std::min<int64_t>(n_, i + minibatch));
  return out;
}

std::vector<int64_t> ReplayBuffer::SelectByReturnPercentile(double percentile) const {
  std::vector<int64_t> selected;
  if (episodes_.empty()) return selected;
  std::vector<double> returns;
  for (const auto& e : episodes_) returns.push_back(e.episode_return);
  std::sort(returns.begin(), returns.end());
  const double p = std::clamp(percentile, 0.0, 100.0) / 100.0;
  const size_t k =
      std::min(returns.size() - 1, static_cast<size_t>(p * (returns.size() - 1) + 0.5));
  const double threshold = returns[k];
  std::vector<int64_t> good;
  for (const auto& e : episodes_)
    if (e.episode_return >= threshold) good.push_back(e.episode_id);
  std::sort(good.begin(), good.end());
  for (int64_t t = 0; t < n_; ++t)
    if (std::binary_search(good.begin(), good.end(), episode_id_[t])) selected.push_back(t);
  return selected;
}

}  // namespace packtree::train
