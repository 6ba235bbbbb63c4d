// The assembled policy network, shared by train/ and deploy/ so they cannot drift apart:
//   node embedding per type -> encoder -> mean pooling (hbar)
//   -> pointer head over the candidate nodes (actor) and value head on hbar (critic),
// with one of two encoders (PolicyConfig::encoder):
//   kSwGan:     SW-GAN layer (sw_gan.h) -> residual feed-forward   (parameters "<name>.gan.*",
//               "<name>.ff.*"; lambda = 0 gives a plain GAT)
//   kReference: the PCT reference encoder (attention.h): scaled dot-product attention with the
//               output projection and a residual, then the residual feed-forward
//               ("<name>.attn.*"); it ignores the node positions.
// The denoiser (diffusion.h) is conditioned on the same hbar and kept as its own object; the model
// layer (model/policy_model.h) registers it in the same parameter store, after these tensors.
//
// Input is a packed ragged batch (segments.h): the valid nodes of state b are rows
// [node_offsets[b], node_offsets[b+1]); each node type k provides its own feature rows and
// the node row each one goes to; candidates are node rows listed per state in cand_rows.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "kernels/attention.h"
#include "kernels/heads.h"
#include "kernels/linear.h"
#include "kernels/parameter_store.h"
#include "kernels/sw_gan.h"

namespace packtree::kernels {

enum class PolicyEncoder { kSwGan, kReference };

struct PolicyConfig {
  PolicyEncoder encoder = PolicyEncoder::kSwGan;
  // Features per node type (here: packed item, candidate placement, incoming item). No default:
  // the sizes belong to the observation writer, and the model layer (model/model_spec.h) takes
  // them from model/observation.h; an empty list is refused at construction.
  std::vector<int> type_features;
  int embed_hidden = 64;
  int dim = 64;
  int ff_hidden = 128;
  int value_hidden = 128;
  int heads = 1;        // attention heads of either encoder (dim must be a multiple for kReference)
  double lambda = 1.0;  // SW-GAN only
  double max_dimension = 10.0;
  double pointer_clip = 10.0;
  // Capacities (checked).
  int max_states = 0;
  int max_nodes_per_state = 0;
  int max_rows = 0;        // total nodes per call
  int max_candidates = 0;  // total candidates per call
  int64_t max_pairs = 0;   // training: sum over states of n_b^2
};

template <typename T>
struct PolicyBatch {
  int num_states = 0;
  const int* node_offsets = nullptr;    // (B + 1)
  std::vector<int> type_rows;           // per node type: number of rows
  std::vector<const T*> type_features;  // per node type: (type_rows[k] x features_k)
  std::vector<const int*> type_dst;     // per node type: node row of each feature row
  const T* positions = nullptr;         // (rows x 3) node positions for the distance penalty
  const int* cand_offsets = nullptr;    // (B + 1)
  const int* cand_rows = nullptr;       // (C) node row of each candidate
  const uint8_t* cand_mask = nullptr;   // (C) nonzero = valid, or null
};

template <typename T>
class PolicyNetwork {
 public:
  PolicyNetwork(ParameterStore<T>* store, const std::string& name, const PolicyConfig& config);
  void Init(Rng& rng, T* params) const;
  const PolicyConfig& config() const { return config_; }
  int64_t Flops(const PolicyBatch<T>& batch) const;  // of one Forward

  // -> log_probs (C), values (B), and hbar() (B x dim). With keep_for_backward the batch's
  // arrays must stay unchanged until Backward. Without it (inference) everything after the
  // embedding runs on blocks of whole states of about kBlockRows nodes, so the activations stay
  // in cache; the outputs are the same bit for bit (every step is per row or per state).
  // Candidates must be node rows of their own state.
  // Forward checks the capacities of config() and aborts beyond them: a caller that sized the
  // network for its own batches (train/, rollout/) has a programmer error there. Callers whose
  // batches come from outside (a C API, a Python module) call TryForward.
  void Forward(const T* params, const PolicyBatch<T>& batch, T* log_probs, T* values,
               bool keep_for_backward);
  // OK when `batch` fits the capacities (kCapacityExceeded naming the capacity and the value
  // otherwise) and is well formed (kInvalidArgument: offsets that do not start at 0 or decrease,
  // a feature array or node row missing, a candidate outside its state). O(nodes + candidates).
  Status CheckBatch(const PolicyBatch<T>& batch, bool keep_for_backward) const;
  // CheckBatch, then Forward; on an error nothing is computed.
  Status TryForward(const T* params, const PolicyBatch<T>& batch, T* log_probs, T* values,
                    bool keep_for_backward);
  // dlog_probs (C), dvalues (B) -> grads (accumulate). dhbar_extra (B x dim, or null) adds a
  // gradient on hbar from elsewhere (e.g. the denoiser's conditioning).
  void Backward(const T* params, T* grads, const T* dlog_probs, const T* dvalues,
                const T* dhbar_extra = nullptr);
  const T* hbar() const { return hbar_.data(); }
  static constexpr int kBlockRows = 512;

 private:
  void ForwardBlocks(const T* params, const PolicyBatch<T>& batch, T* log_probs, T* values);
  // Run one encoder: h0 (rows x dim) -> h1 (rows x dim); positions are for SW-GAN only.
  void Encode(const T* params, int num_states, const int* offsets, const T* h0, const T* positions,
              T* h1, bool keep_for_backward);

  PolicyConfig config_;
  NodeEmbedding<T> embed_;
  // Registered in this order (the parameter layout): embedding, encoder, pointer, value.
  std::optional<SwGanLayer<T>> gan_;
  std::optional<Mlp<T>> ff_;
  std::optional<AttentionEncoder<T>> attn_;
  std::optional<PointerHead<T>> pointer_;
  std::optional<ValueHead<T>> value_;
  std::vector<T> h0_, g_, ff_out_, h1_, hbar_, cand_;
  std::vector<T> dh0_, dg_, dh1_, dhbar_, dhbar_value_, dcand_;
  std::vector<int> block_offsets_, block_cand_offsets_;  // (max_states + 1)
  const PolicyBatch<T>* batch_ = nullptr;
};

}  // namespace packtree::kernels
