#include "kernels/heads.h"

#include <cmath>
#include <limits>

#include "core/status.h"
#include "kernels/internal/fast_math.h"
#include "kernels/internal/matmul.h"
#include "kernels/kernel_path.h"

namespace packtree::kernels {

template <typename T>
PointerHead<T>::PointerHead(ParameterStore<T>* store, const std::string& name,
                            const PointerHeadConfig& config)
    : config_(config),
      wq_(store->Add(name + ".wq", config.dim, config.key_dim)),
      wk_(store->Add(name + ".wk", config.dim, config.key_dim)) {
  PACKTREE_CHECK_MSG(config.max_states > 0 && config.max_candidates > 0,
                     "PointerHeadConfig: set max_states and max_candidates");
  q_.resize(static_cast<size_t>(config.max_states) * config.key_dim);
  dq_.resize(q_.size());
  qk_.resize(static_cast<size_t>(config.max_states) * config.dim);
  dqk_.resize(qk_.size());
  tanh_.resize(config.max_candidates);
  log_probs_.resize(config.max_candidates);
}

template <typename T>
void PointerHead<T>::Init(Rng& rng, T* params) const {
  InitGlorotUniform(wq_, rng, params);
  InitGlorotUniform(wk_, rng, params);
}

template <typename T>
int64_t PointerHead<T>::Flops(int num_states, int num_candidates) const {
  const int64_t d = config_.dim, kd = config_.key_dim;
  return 4LL * num_states * d * kd + 2LL * num_candidates * d + 10LL * num_candidates;
}

template <typename T>
void PointerHead<T>::Forward(const T* params, int num_states, const int* cand_offsets,
                             const T* hbar, const T* candidates, const uint8_t* mask,
                             T* log_probs) {
  const int total = cand_offsets[num_states];
  const int d = config_.dim, kd = config_.key_dim;
  PACKTREE_CHECK_MSG(num_states <= config_.max_states, "PointerHead: too many states");
  PACKTREE_CHECK_MSG(total <= config_.max_candidates, "PointerHead: too many candidates");
  MatMulBias(num_states, d, kd, hbar, params + wq_.offset, static_cast<const T*>(nullptr),
             q_.data());
  // qk (B x dim) = q Wk^T, so that q_b . k_j = qk_b . c_j.
  internal::Gemm(false, true, num_states, d, kd, q_.data(), kd, params + wk_.offset, kd, qk_.data(),
                 d, false);
  const T scale = T(1) / std::sqrt(static_cast<T>(kd));
  const T clip = static_cast<T>(config_.clip);
  const bool reference = UseReference();
  for (int b = 0; b < num_states; ++b) {
    // A state with no leaf at all (scheme none's first pass, before the proposals) has no
    // distribution; one whose leaves are all masked out is an error.
    if (cand_offsets[b] == cand_offsets[b + 1]) continue;
    const T* qb = qk_.data() + static_cast<size_t>(b) * d;
    T max_logit = -std::numeric_limits<T>::infinity();
    for (int j = cand_offsets[b]; j < cand_offsets[b + 1]; ++j) {
      const T* cj = candidates + static_cast<size_t>(j) * d;
      const T dot = reference ? internal::DotSerial(d, qb, cj) : internal::DotOf(d, qb, cj);
      tanh_[j] = std::tanh(dot * scale);
      if (!mask || mask[j]) max_logit = std::max(max_logit, clip * tanh_[j]);
    }
    PACKTREE_CHECK_MSG(max_logit > -std::numeric_limits<T>::infinity(),
                       "PointerHead: a state has no valid candidate");
    T sum = 0;
    for (int j = cand_offsets[b]; j < cand_offsets[b + 1]; ++j) {
      if (!mask || mask[j]) sum += std::exp(clip * tanh_[j] - max_logit);
    }
    const T log_z = max_logit + std::log(sum);
    for (int j = cand_offsets[b]; j < cand_offsets[b + 1]; ++j) {
      log_probs[j] =
          (!mask || mask[j]) ? clip * tanh_[j] - log_z : -std::numeric_limits<T>::infinity();
      log_probs_[j] = log_probs[j];
    }
  }
  hbar_ = hbar;
  candidates_ = candidates;
  cand_offsets_ = cand_offsets;
  mask_ = mask;
  num_states_ = num_states;
}

template <typename T>
void PointerHead<T>::Backward(const T* params, T* grads, const T* dlog_probs, T* dhbar,
                              T* dcandidates) {
  const int num_states = num_states_;
  const int* off = cand_offsets_;
  const int d = config_.dim, kd = config_.key_dim;
  const T scale = T(1) / std::sqrt(static_cast<T>(kd));
  const T clip = static_cast<T>(config_.clip);
  // raw_j = qk_b . c_j: dqk_b = sum_j draw_j c_j, dc_j = draw_j qk_b.
  std::fill(dqk_.begin(), dqk_.begin() + static_cast<size_t>(num_states) * d, T(0));
  for (int b = 0; b < num_states; ++b) {
    T gsum = 0;
    for (int j = off[b]; j < off[b + 1]; ++j) {
      if (!mask_ || mask_[j]) gsum += dlog_probs[j];
    }
    const T* qb = qk_.data() + static_cast<size_t>(b) * d;
    T* dqb = dqk_.data() + static_cast<size_t>(b) * d;
    for (int j = off[b]; j < off[b + 1]; ++j) {
      T* dcj = dcandidates ? dcandidates + static_cast<size_t>(j) * d : nullptr;
      if (mask_ && !mask_[j]) {
        if (dcj) std::fill(dcj, dcj + d, T(0));
        continue;
      }
      const T dlogit = dlog_probs[j] - std::exp(log_probs_[j]) * gsum;
      const T draw = dlogit * clip * (T(1) - tanh_[j] * tanh_[j]) * scale;
      const T* cj = candidates_ + static_cast<size_t>(j) * d;
      for (int c = 0; c < d; ++c) dqb[c] += draw * cj[c];
      if (dcj) {
        for (int c = 0; c < d; ++c) dcj[c] = draw * qb[c];
      }
    }
  }
  // qk = q Wk^T: dq = dqk Wk, dWk += dqk^T q.
  internal::Gemm(false, false, num_states, kd, d, dqk_.data(), d, params + wk_.offset, kd,
                 dq_.data(), kd, false);
  internal::Gemm(true, false, d, kd, num_states, dqk_.data(), d, q_.data(), kd, grads + wk_.offset,
                 kd, true);
  LinearBackward(num_states, d, kd, hbar_, params + wq_.offset, dq_.data(), dhbar,
                 grads + wq_.offset, static_cast<T*>(nullptr));
}

template class PointerHead<float>;
template class PointerHead<double>;

}  // namespace packtree::kernels
