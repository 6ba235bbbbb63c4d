#include "kernels/policy.h"

#include <algorithm>
#include <string>

#include "core/status.h"
#include "kernels/segments.h"

namespace packtree::kernels {
namespace {

std::vector<std::vector<int>> TypeDims(const PolicyConfig& c) {
  PACKTREE_CHECK_MSG(!c.type_features.empty() &&
                         *std::min_element(c.type_features.begin(), c.type_features.end()) > 0,
                     "PolicyConfig: type_features must list a positive size per node type");
  std::vector<std::vector<int>> dims;
  for (int f : c.type_features) dims.push_back({f, c.embed_hidden, c.dim});
  return dims;
}

SwGanConfig GanConfig(const PolicyConfig& c) {
  SwGanConfig g;
  g.in_dim = c.dim;
  g.head_dim = c.dim / c.heads;
  g.heads = c.heads;
  g.lambda = c.lambda;
  g.max_dimension = c.max_dimension;
  g.max_rows = c.max_rows;
  g.max_nodes_per_state = c.max_nodes_per_state;
  g.max_pairs = c.max_pairs;
  return g;
}

AttentionEncoderConfig AttnConfig(const PolicyConfig& c) {
  AttentionEncoderConfig a;
  a.dim = c.dim;
  a.heads = c.heads;
  a.ff_hidden = c.ff_hidden;
  a.max_rows = c.max_rows;
  a.max_nodes_per_state = c.max_nodes_per_state;
  a.max_pairs = c.max_pairs;
  return a;
}

PointerHeadConfig PointerConfig(const PolicyConfig& c) {
  PointerHeadConfig p;
  p.dim = c.dim;
  p.key_dim = c.dim;
  p.clip = c.pointer_clip;
  p.max_states = c.max_states;
  p.max_candidates = c.max_candidates;
  return p;
}

}  // namespace

template <typename T>
PolicyNetwork<T>::PolicyNetwork(ParameterStore<T>* store, const std::string& name,
                                const PolicyConfig& config)
    : config_(config), embed_(store, name + ".embed", TypeDims(config), config.max_rows) {
  PACKTREE_CHECK_MSG(config.heads > 0 && config.dim % config.heads == 0,
                     "PolicyConfig: dim must be a multiple of heads");
  if (config.encoder == PolicyEncoder::kSwGan) {
    gan_.emplace(store, name + ".gan", GanConfig(config));
    ff_.emplace(store, name + ".ff", std::vector<int>{config.dim, config.ff_hidden, config.dim},
                config.max_rows);
  } else {
    attn_.emplace(store, name + ".attn", AttnConfig(config));
  }
  pointer_.emplace(store, name + ".pointer", PointerConfig(config));
  value_.emplace(store, name + ".value", std::vector<int>{config.dim, config.value_hidden, 1},
                 config.max_states);
  const size_t rows = static_cast<size_t>(config.max_rows) * config.dim;
  for (auto* v : {&h0_, &g_, &ff_out_, &h1_, &dh0_, &dg_, &dh1_}) v->resize(rows);
  const size_t states = static_cast<size_t>(config.max_states) * config.dim;
  for (auto* v : {&hbar_, &dhbar_, &dhbar_value_}) v->resize(states);
  const size_t cands = static_cast<size_t>(config.max_candidates) * config.dim;
  cand_.resize(cands);
  dcand_.resize(cands);
  block_offsets_.resize(static_cast<size_t>(config.max_states) + 1);
  block_cand_offsets_.resize(static_cast<size_t>(config.max_states) + 1);
}

template <typename T>
void PolicyNetwork<T>::Init(Rng& rng, T* params) const {
  embed_.Init(rng, params);
  if (gan_) {
    gan_->Init(rng, params);
    ff_->Init(rng, params);
  } else {
    attn_->Init(rng, params);
  }
  pointer_->Init(rng, params);
  value_->Init(rng, params);
}

template <typename T>
int64_t PolicyNetwork<T>::Flops(const PolicyBatch<T>& batch) const {
  const int b = batch.num_states;
  const int rows = batch.node_offsets[b];
  const int cands = batch.cand_offsets[b];
  const int64_t encoder = gan_ ? gan_->Flops(b, batch.node_offsets) + ff_->Flops(rows)
                               : attn_->Flops(b, batch.node_offsets);
  return embed_.Flops(batch.type_rows.data()) + encoder + pointer_->Flops(b, cands) +
         value_->Flops(b);
}

template <typename T>
void PolicyNetwork<T>::Encode(const T* params, int num_states, const int* offsets, const T* h0,
                              const T* positions, T* h1, bool keep_for_backward) {
  const int rows = offsets[num_states];
  if (attn_) {
    attn_->Forward(params, num_states, offsets, h0, h1, keep_for_backward);
    return;
  }
  // h1 = g + ff(g), g = SW-GAN(h0)
  gan_->Forward(params, num_states, offsets, h0, positions, g_.data(), keep_for_backward);
  ff_->Forward(params, rows, g_.data(), ff_out_.data());
  const size_t n = static_cast<size_t>(rows) * config_.dim;
  for (size_t i = 0; i < n; ++i) h1[i] = g_[i] + ff_out_[i];
}

template <typename T>
void PolicyNetwork<T>::Forward(const T* params, const PolicyBatch<T>& batch, T* log_probs,
                               T* values, bool keep_for_backward) {
  const int b = batch.num_states;
  const int rows = batch.node_offsets[b];
  const int cands = batch.cand_offsets[b];
  const int d = config_.dim;
  PACKTREE_CHECK_MSG(b <= config_.max_states, "PolicyNetwork: too many states");
  PACKTREE_CHECK_MSG(rows <= config_.max_rows, "PolicyNetwork: too many nodes");
  PACKTREE_CHECK_MSG(static_cast<int>(batch.type_rows.size()) == embed_.num_types(),
                     "PolicyNetwork: one feature array per node type");
  embed_.Forward(params, batch.type_rows.data(), batch.type_features.data(), batch.type_dst.data(),
                 h0_.data());
  if (!keep_for_backward) {
    ForwardBlocks(params, batch, log_probs, values);
    return;
  }
  Encode(params, b, batch.node_offsets, h0_.data(), batch.positions, h1_.data(), true);
  SegmentMeanForward(b, batch.node_offsets, d, h1_.data(), hbar_.data());
  GatherRows(cands, d, batch.cand_rows, h1_.data(), cand_.data());
  pointer_->Forward(params, b, batch.cand_offsets, hbar_.data(), cand_.data(), batch.cand_mask,
                    log_probs);
  value_->Forward(params, b, hbar_.data(), values);
  batch_ = &batch;
}

template <typename T>
Status PolicyNetwork<T>::CheckBatch(const PolicyBatch<T>& batch, bool keep_for_backward) const {
  const PolicyConfig& c = config_;
  const int b = batch.num_states;
  auto capacity = [](const char* what, int64_t value, const char* field, int64_t limit) {
    return CapacityExceeded("PolicyNetwork: " + std::to_string(value) + " " + what + " exceed " +
                            field + " = " + std::to_string(limit));
  };
  if (b < 0) return InvalidArgument("PolicyNetwork: negative num_states");
  if (b > c.max_states) return capacity("states", b, "max_states", c.max_states);
  if (!batch.node_offsets || !batch.cand_offsets)
    return InvalidArgument("PolicyNetwork: node_offsets and cand_offsets are required");
  if (batch.node_offsets[0] != 0 || batch.cand_offsets[0] != 0)
    return InvalidArgument("PolicyNetwork: node_offsets and cand_offsets must start at 0");
  int64_t pairs = 0;
  int max_n = 0;
  for (int s = 0; s < b; ++s) {
    const int n = batch.node_offsets[s + 1] - batch.node_offsets[s];
    if (n < 0 || batch.cand_offsets[s + 1] < batch.cand_offsets[s])
      return InvalidArgument("PolicyNetwork: offsets decrease at state " + std::to_string(s));
    max_n = std::max(max_n, n);
    pairs += static_cast<int64_t>(n) * n;
  }
  const int rows = batch.node_offsets[b];
  const int cands = batch.cand_offsets[b];
  if (rows > c.max_rows) return capacity("nodes", rows, "max_rows", c.max_rows);
  if (max_n > c.max_nodes_per_state)
    return capacity("nodes in one state", max_n, "max_nodes_per_state", c.max_nodes_per_state);
  if (keep_for_backward && pairs > c.max_pairs)
    return capacity("attention pairs", pairs, "max_pairs", c.max_pairs);
  if (cands > c.max_candidates)
    return capacity("candidates", cands, "max_candidates", c.max_candidates);
  const size_t types = static_cast<size_t>(embed_.num_types());
  if (batch.type_rows.size() != types || batch.type_features.size() != types ||
      batch.type_dst.size() != types)
    return InvalidArgument("PolicyNetwork: one feature array per node type (" +
                           std::to_string(types) + ")");
  for (size_t k = 0; k < types; ++k) {
    const int n = batch.type_rows[k];
    if (n < 0) return InvalidArgument("PolicyNetwork: negative row count of a node type");
    if (n > c.max_rows) return capacity("rows of one node type", n, "max_rows", c.max_rows);
    if (n > 0 && (!batch.type_features[k] || !batch.type_dst[k]))
      return InvalidArgument("PolicyNetwork: node type " + std::to_string(k) +
                             " has rows but no features or node rows");
    for (int i = 0; i < n; ++i) {
      if (batch.type_dst[k][i] < 0 || batch.type_dst[k][i] >= rows)
        return InvalidArgument("PolicyNetwork: node type " + std::to_string(k) + " row " +
                               std::to_string(i) + " goes to a node outside the batch");
    }
  }
  if (gan_ && c.lambda != 0 && rows > 0 && !batch.positions)
    return InvalidArgument("PolicyNetwork: the SW-GAN distance penalty needs positions");
  if (cands > 0 && !batch.cand_rows) return InvalidArgument("PolicyNetwork: cand_rows missing");
  for (int s = 0; s < b; ++s) {
    for (int j = batch.cand_offsets[s]; j < batch.cand_offsets[s + 1]; ++j) {
      const int row = batch.cand_rows[j];
      if (row < batch.node_offsets[s] || row >= batch.node_offsets[s + 1])
        return InvalidArgument("PolicyNetwork: candidate " + std::to_string(j) +
                               " is not a node of its state " + std::to_string(s));
    }
  }
  return Status::Ok();
}

template <typename T>
Status PolicyNetwork<T>::TryForward(const T* params, const PolicyBatch<T>& batch, T* log_probs,
                                    T* values, bool keep_for_backward) {
  PACKTREE_RETURN_IF_ERROR(CheckBatch(batch, keep_for_backward));
  Forward(params, batch, log_probs, values, keep_for_backward);
  return Status::Ok();
}

template <typename T>
void PolicyNetwork<T>::ForwardBlocks(const T* params, const PolicyBatch<T>& batch, T* log_probs,
                                     T* values) {
  const int b = batch.num_states;
  const int d = config_.dim;
  const int* off = batch.node_offsets;
  const int* coff = batch.cand_offsets;
  for (int b0 = 0; b0 < b;) {
    // A block of whole states, about kBlockRows node rows (at least one state).
    int b1 = b0 + 1;
    while (b1 < b && off[b1 + 1] - off[b0] <= kBlockRows) ++b1;
    const int nb = b1 - b0, base = off[b0], rows = off[b1] - base;
    const int c0 = coff[b0], cands = coff[b1] - c0;
    for (int i = 0; i <= nb; ++i) {
      block_offsets_[i] = off[b0 + i] - base;
      block_cand_offsets_[i] = coff[b0 + i] - c0;
    }
    // The block's activations live at the start of the workspaces (they stay in cache).
    Encode(params, nb, block_offsets_.data(), h0_.data() + static_cast<size_t>(base) * d,
           batch.positions ? batch.positions + static_cast<size_t>(base) * 3 : nullptr, h1_.data(),
           false);
    T* hbar = hbar_.data() + static_cast<size_t>(b0) * d;
    SegmentMeanForward(nb, block_offsets_.data(), d, h1_.data(), hbar);
    for (int j = 0; j < cands; ++j) {
      const int row = batch.cand_rows[c0 + j] - base;
      PACKTREE_CHECK_MSG(row >= 0 && row < rows, "PolicyNetwork: a candidate outside its state");
      std::copy_n(h1_.data() + static_cast<size_t>(row) * d, d,
                  cand_.data() + static_cast<size_t>(j) * d);
    }
    pointer_->Forward(params, nb, block_cand_offsets_.data(), hbar, cand_.data(),
                      batch.cand_mask ? batch.cand_mask + c0 : nullptr, log_probs + c0);
    b0 = b1;
  }
  value_->Forward(params, b, hbar_.data(), values);
  batch_ = nullptr;
}

template <typename T>
void PolicyNetwork<T>::Backward(const T* params, T* grads, const T* dlog_probs, const T* dvalues,
                                const T* dhbar_extra) {
  PACKTREE_CHECK_MSG(batch_ != nullptr,
                     "PolicyNetwork::Backward needs Forward(..., keep_for_backward=true)");
  const PolicyBatch<T>& batch = *batch_;
  const int b = batch.num_states;
  const int rows = batch.node_offsets[b];
  const int cands = batch.cand_offsets[b];
  const int d = config_.dim;
  pointer_->Backward(params, grads, dlog_probs, dhbar_.data(), dcand_.data());
  value_->Backward(params, grads, dvalues, dhbar_value_.data());
  const size_t nb = static_cast<size_t>(b) * d;
  for (size_t i = 0; i < nb; ++i)
    dhbar_[i] += dhbar_value_[i] + (dhbar_extra ? dhbar_extra[i] : T(0));
  SegmentMeanBackward(b, batch.node_offsets, d, dhbar_.data(), dh1_.data());
  ScatterAddRows(cands, d, batch.cand_rows, dcand_.data(), dh1_.data());
  if (attn_) {
    attn_->Backward(params, grads, dh1_.data(), dh0_.data());
  } else {
    // h1 = g + ff(g)
    ff_->Backward(params, grads, dh1_.data(), dg_.data());
    const size_t n = static_cast<size_t>(rows) * d;
    for (size_t i = 0; i < n; ++i) dg_[i] += dh1_[i];
    gan_->Backward(params, grads, dg_.data(), dh0_.data());
  }
  embed_.Backward(params, grads, dh0_.data(), nullptr);
}

template class PolicyNetwork<float>;
template class PolicyNetwork<double>;

}  // namespace packtree::kernels
