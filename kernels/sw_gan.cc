#include "kernels/sw_gan.h"

#include <algorithm>
#include <cmath>

#include "core/status.h"
#include "kernels/internal/attention_rows.h"
#include "kernels/internal/matmul.h"
#include "kernels/internal/softmax.h"
#include "kernels/kernel_path.h"

namespace packtree::kernels {
namespace {

// Row stride of the fast path's attention blocks: whole 16-value chunks, so the softmax passes
// have no scalar tails (the reference path keeps ld = n).
constexpr int kRowAlign = 16;
inline int PaddedRow(int n) { return (n + kRowAlign - 1) / kRowAlign * kRowAlign; }

// Copies the first n columns of rows of stride ld into a contiguous (n x n) block.
template <typename T>
void CompactRows(int n, int ld, const T* src, T* dst) {
  for (int i = 0; i < n; ++i) {
    std::copy_n(src + static_cast<size_t>(i) * ld, n, dst + static_cast<size_t>(i) * n);
  }
}

// The score before the LeakyReLU; Forward and Backward share it so the branch agrees.
template <typename T>
inline T Score(T s, T t, T penalty, const T* dist, int ij) {
  return dist ? s + t - penalty * dist[ij] : s + t;
}

// One node's share of the score weights' backward, head slice of dh values: gz += ds a_src +
// dt a_dst, g_src += ds z, g_dst += dt z. The five buffers never overlap (restrict lets GCC
// vectorise; inline, the same loop stays scalar for fear of aliasing).
template <typename T>
void ScoreGradRow(int dh, T ds, T dt, const T* __restrict a_src, const T* __restrict a_dst,
                  const T* __restrict z, T* __restrict gz, T* __restrict g_src,
                  T* __restrict g_dst) {
  for (int d = 0; d < dh; ++d) {
    gz[d] += ds * a_src[d] + dt * a_dst[d];
    g_src[d] += ds * z[d];
    g_dst[d] += dt * z[d];
  }
}

}  // namespace

template <typename T>
SwGanLayer<T>::SwGanLayer(ParameterStore<T>* store, const std::string& name,
                          const SwGanConfig& config)
    : config_(config),
      w_(store->Add(name + ".w", config.in_dim, config.heads * config.head_dim)),
      a_src_(store->Add(name + ".a_src", config.heads, config.head_dim)),
      a_dst_(store->Add(name + ".a_dst", config.heads, config.head_dim)) {
  PACKTREE_CHECK_MSG(config.max_rows > 0 && config.max_nodes_per_state > 0,
                     "SwGanConfig: set max_rows and max_nodes_per_state");
  PACKTREE_CHECK(config.max_dimension > 0);
  const size_t rows = config.max_rows, hd = out_dim(), heads = config.heads;
  const size_t square =
      static_cast<size_t>(config.max_nodes_per_state) * config.max_nodes_per_state;
  const size_t pairs = std::max<size_t>(square, config.max_pairs);
  z_.resize(rows * hd);
  s_.resize(rows * heads);
  t_.resize(rows * heads);
  o_.resize(rows * hd);
  alpha_.resize(pairs * heads);
  dist_.resize(pairs);
  grad_o_.resize(rows * hd);
  grad_z_.resize(rows * hd);
  grad_alpha_.resize(square);
  const size_t padded = PaddedRow(config.max_nodes_per_state);
  grad_s_.resize(config.max_nodes_per_state);
  grad_t_.resize(padded);
  pos_.resize(3 * padded);
  trow_.resize(padded);
  block_alpha_.resize(config.max_nodes_per_state * padded);
  block_dist_.resize(config.max_nodes_per_state * padded);
}

template <typename T>
void SwGanLayer<T>::Init(Rng& rng, T* params) const {
  InitGlorotUniform(w_, rng, params);
  // Fan of a_m^T [z_i || z_j]: 2 * head_dim -> 1.
  const T bound = static_cast<T>(std::sqrt(6.0 / (2 * config_.head_dim + 1)));
  InitUniform(a_src_, -bound, bound, rng, params);
  InitUniform(a_dst_, -bound, bound, rng, params);
}

template <typename T>
int64_t SwGanLayer<T>::Flops(int num_states, const int* offsets) const {
  const int64_t hd = out_dim();
  int64_t f = 2LL * offsets[num_states] * config_.in_dim * hd;  // z = h W
  f += 4LL * offsets[num_states] * hd;                          // s, t
  for (int b = 0; b < num_states; ++b) {
    const int64_t n = offsets[b + 1] - offsets[b];
    f += 2 * n * n * hd + 8 * n * n * config_.heads;  // aggregation + scores/softmax
  }
  return f;
}

template <typename T>
void SwGanLayer<T>::Forward(const T* params, int num_states, const int* offsets, const T* h,
                            const T* positions, T* out, bool keep_for_backward) {
  const SwGanConfig& c = config_;
  const int rows = offsets[num_states];
  const int hd = out_dim(), heads = c.heads, dh = c.head_dim;
  PACKTREE_CHECK_MSG(rows <= c.max_rows, "SwGanLayer::Forward: rows exceed max_rows");
  const T penalty = static_cast<T>(c.lambda / c.max_dimension);
  const T slope = static_cast<T>(c.attention_slope);
  const T* w = params + w_.offset;
  const T* a_src = params + a_src_.offset;
  const T* a_dst = params + a_dst_.offset;

  MatMulBias(rows, c.in_dim, hd, h, w, static_cast<const T*>(nullptr), z_.data());
  const bool reference = UseReference();
  for (int r = 0; r < rows; ++r) {
    const T* zr = z_.data() + static_cast<size_t>(r) * hd;
    for (int k = 0; k < heads; ++k) {
      const T* src = a_src + k * dh;
      const T* dst = a_dst + k * dh;
      const T* zk = zr + k * dh;
      s_[r * heads + k] =
          reference ? internal::DotSerial(dh, src, zk) : internal::DotOf(dh, src, zk);
      t_[r * heads + k] =
          reference ? internal::DotSerial(dh, dst, zk) : internal::DotOf(dh, dst, zk);
    }
  }
  // Inference writes sigma(alpha z) straight to `out`; training keeps o = alpha z for Backward.
  const Activation act = keep_for_backward ? Activation::kIdentity : c.activation;
  const T act_slope = static_cast<T>(c.activation_slope);
  T* agg = keep_for_backward ? o_.data() : out;

  int64_t pair_base = 0;
  for (int b = 0; b < num_states; ++b) {
    const int r0 = offsets[b], n = offsets[b + 1] - offsets[b];
    PACKTREE_CHECK_MSG(n <= c.max_nodes_per_state, "SwGanLayer: state has too many nodes");
    if (n == 0) continue;
    const int64_t pairs = static_cast<int64_t>(n) * n;
    if (keep_for_backward) {
      PACKTREE_CHECK_MSG(pair_base + pairs <= c.max_pairs,
                         "SwGanLayer: attention matrices exceed max_pairs");
    }
    // Kept for Backward: compact (n x n) blocks at pair_base.
    T* kept_dist = keep_for_backward ? dist_.data() + pair_base : dist_.data();
    T* kept_alpha = keep_for_backward ? alpha_.data() + pair_base * heads : alpha_.data();
    // The fast path works on padded rows (stride ld) and copies the kept blocks out.
    const int ld = reference ? n : PaddedRow(n);
    T* dist = reference ? kept_dist : block_dist_.data();
    const bool use_dist = penalty != T(0);
    if (use_dist) {
      const T* p = positions + static_cast<size_t>(r0) * 3;
      if (reference) {
        internal::PairDistances(n, ld, p, dist, pos_.data());
      } else {
        internal::FastPairDistances(n, ld, p, dist, pos_.data());
      }
      if (!reference && keep_for_backward) CompactRows(n, ld, dist, kept_dist);
    }
    for (int k = 0; k < heads; ++k) {
      T* a = reference ? kept_alpha + k * pairs : block_alpha_.data();
      const T* sk = s_.data() + r0 * heads + k;
      const T* tk = t_.data() + r0 * heads + k;
      const T* dk = use_dist ? dist : static_cast<const T*>(nullptr);
      if (reference) {
        internal::AttentionSoftmax<true>(n, ld, sk, tk, heads, dk, penalty, slope, a,
                                         grad_t_.data());
      } else {
        internal::FastAttentionSoftmax(n, ld, sk, tk, heads, dk, penalty, slope, a, grad_t_.data());
      }
      // o (n x dh) = alpha (n x n) z (n x dh): the register-tile product, rows independent.
      internal::RowMatMul(n, n, dh, a, ld, z_.data() + static_cast<size_t>(r0) * hd + k * dh, hd,
                          static_cast<const T*>(nullptr), act, act_slope,
                          agg + static_cast<size_t>(r0) * hd + k * dh, hd);
      if (!reference && keep_for_backward) CompactRows(n, ld, a, kept_alpha + k * pairs);
    }
    pair_base += pairs;
  }
  if (keep_for_backward) ActivationForward(rows * hd, c.activation, act_slope, o_.data(), out);

  h_ = h;
  offsets_ = offsets;
  num_states_ = num_states;
  kept_ = keep_for_backward;
}

template <typename T>
void SwGanLayer<T>::Backward(const T* params, T* grads, const T* dout, T* dh_out) {
  PACKTREE_CHECK_MSG(kept_, "SwGanLayer::Backward needs Forward(..., keep_for_backward=true)");
  const SwGanConfig& c = config_;
  const int* offsets = offsets_;
  const int rows = offsets[num_states_];
  const int hd = out_dim(), heads = c.heads, dh = c.head_dim;
  const T penalty = static_cast<T>(c.lambda / c.max_dimension);
  const T slope = static_cast<T>(c.attention_slope);
  const T act_slope = static_cast<T>(c.activation_slope);
  const bool use_dist = penalty != T(0);
  const bool reference = UseReference();
  const T* a_src = params + a_src_.offset;
  const T* a_dst = params + a_dst_.offset;
  T* g_src = grads + a_src_.offset;
  T* g_dst = grads + a_dst_.offset;
  const size_t n_out = static_cast<size_t>(rows) * hd;

  T* grad_z = grad_z_.data();
  T* grad_o = grad_o_.data();
  // sigma' (tanh needs sigma(o): recompute it into grad_z as scratch).
  ActivationForward(static_cast<int>(n_out), c.activation, act_slope, o_.data(), grad_z);
  ActivationBackward(static_cast<int>(n_out), c.activation, act_slope, o_.data(), grad_z, dout,
                     grad_o);
  std::fill(grad_z, grad_z + n_out, T(0));

  int64_t pair_base = 0;
  for (int b = 0; b < num_states_; ++b) {
    const int r0 = offsets[b], n = offsets[b + 1] - offsets[b];
    if (n == 0) continue;
    const int64_t pairs = static_cast<int64_t>(n) * n;
    const T* dist = use_dist ? dist_.data() + pair_base : nullptr;
    const T* alpha = alpha_.data() + pair_base * heads;
    for (int k = 0; k < heads; ++k) {
      const T* a = alpha + k * pairs;
      const size_t col = static_cast<size_t>(r0) * hd + k * dh;
      T* da = grad_alpha_.data();
      // dalpha_ij = grad_o_i . z_j;  grad_z_j += sum_i alpha_ij grad_o_i
      internal::Gemm(false, true, n, n, dh, grad_o + col, hd, z_.data() + col, hd, da, n, false);
      internal::Gemm(true, false, n, dh, n, a, n, grad_o + col, hd, grad_z + col, hd, true);
      T* ds = grad_s_.data();
      T* dt = grad_t_.data();
      std::fill(ds, ds + n, T(0));
      std::fill(dt, dt + n, T(0));
      const T* s = s_.data() + r0 * heads + k;
      const T* t = t_.data() + r0 * heads + k;
      if (reference) {
        for (int i = 0; i < n; ++i) {
          const T* ai = a + static_cast<size_t>(i) * n;
          T* dai = da + static_cast<size_t>(i) * n;
          T dot = 0;
          for (int j = 0; j < n; ++j) dot += ai[j] * dai[j];
          T dsi = 0;
          for (int j = 0; j < n; ++j) {
            const T de = ai[j] * (dai[j] - dot);
            const T u = Score(s[i * heads], t[j * heads], penalty, dist, i * n + j);
            const T du = u > T(0) ? de : slope * de;
            dsi += du;
            dt[j] += du;
          }
          ds[i] = dsi;
        }
      } else {
        // The same terms with t in a contiguous row and 16 partial sums for ds_i (vectorizes).
        T* trow = trow_.data();
        for (int j = 0; j < n; ++j) trow[j] = t[j * heads];
        for (int i = 0; i < n; ++i) {
          const T* ai = a + static_cast<size_t>(i) * n;
          const T* dai = da + static_cast<size_t>(i) * n;
          const T* di = dist ? dist + static_cast<size_t>(i) * n : nullptr;
          const T si = s[i * heads];
          const T dot = internal::DotOf(n, ai, dai);
          constexpr int kParts = 16;
          T part[kParts] = {};
          auto term = [&](int j) {
            const T de = ai[j] * (dai[j] - dot);
            const T u = di ? si + trow[j] - penalty * di[j] : si + trow[j];  // = Score()
            const T du = u > T(0) ? de : slope * de;
            dt[j] += du;
            return du;
          };
          int j = 0;
          for (; j + kParts <= n; j += kParts) {
            for (int l = 0; l < kParts; ++l) part[l] += term(j + l);
          }
          T dsi = 0;
          for (int l = 0; l < kParts; ++l) dsi += part[l];
          for (; j < n; ++j) dsi += term(j);
          ds[i] = dsi;
        }
      }
      for (int i = 0; i < n; ++i)
        ScoreGradRow(dh, ds[i], dt[i], a_src + k * dh, a_dst + k * dh,
                     z_.data() + static_cast<size_t>(r0 + i) * hd + k * dh,
                     grad_z + static_cast<size_t>(r0 + i) * hd + k * dh, g_src + k * dh,
                     g_dst + k * dh);
    }
    pair_base += pairs;
  }
  LinearBackward(rows, c.in_dim, hd, h_, params + w_.offset, grad_z, dh_out, grads + w_.offset,
                 static_cast<T*>(nullptr));
}

template class SwGanLayer<float>;
template class SwGanLayer<double>;

}  // namespace packtree::kernels
