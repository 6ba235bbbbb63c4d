#include "kernels/diffusion.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/status.h"

namespace packtree::kernels {

DiffusionSchedule DiffusionSchedule::Linear(int steps, double beta_start, double beta_end) {
  PACKTREE_CHECK(steps >= 1);
  DiffusionSchedule s;
  double bar = 1.0;
  for (int i = 0; i < steps; ++i) {
    const double beta =
        steps == 1 ? beta_start : beta_start + (beta_end - beta_start) * i / (steps - 1);
    bar *= 1.0 - beta;
    s.beta.push_back(beta);
    s.alpha.push_back(1.0 - beta);
    s.alpha_bar.push_back(bar);
  }
  return s;
}

template <typename T>
void DiffusionQSample(const DiffusionSchedule& s, int rows, int dim, const int* t, const T* x0,
                      const T* noise, T* x_t) {
  for (int r = 0; r < rows; ++r) {
    PACKTREE_CHECK(t[r] >= 1 && t[r] <= s.steps());
    const T a = static_cast<T>(std::sqrt(s.alpha_bar[t[r] - 1]));
    const T b = static_cast<T>(std::sqrt(1.0 - s.alpha_bar[t[r] - 1]));
    for (int d = 0; d < dim; ++d) {
      const size_t i = static_cast<size_t>(r) * dim + d;
      x_t[i] = a * x0[i] + b * noise[i];
    }
  }
}

template <typename T>
void DiffusionReverseMean(const DiffusionSchedule& s, int rows, int dim, int t, const T* x_t,
                          const T* eps, T* mean) {
  PACKTREE_CHECK(t >= 1 && t <= s.steps());
  const T inv_sqrt_alpha = static_cast<T>(1.0 / std::sqrt(s.alpha[t - 1]));
  const T coef = static_cast<T>(s.beta[t - 1] / std::sqrt(1.0 - s.alpha_bar[t - 1]));
  const size_t n = static_cast<size_t>(rows) * dim;
  for (size_t i = 0; i < n; ++i) mean[i] = (x_t[i] - coef * eps[i]) * inv_sqrt_alpha;
}

template <typename T>
void DdpmStep(const DiffusionSchedule& s, int rows, int dim, int t, const T* eps, const T* z,
              T* x) {
  DiffusionReverseMean(s, rows, dim, t, x, eps, x);
  if (t == 1) return;
  const double var = s.beta[t - 1] * (1.0 - s.alpha_bar[t - 2]) / (1.0 - s.alpha_bar[t - 1]);
  const T sigma = static_cast<T>(std::sqrt(var));
  const size_t n = static_cast<size_t>(rows) * dim;
  for (size_t i = 0; i < n; ++i) x[i] += sigma * z[i];
}

template <typename T>
void DdimStep(const DiffusionSchedule& s, int rows, int dim, int t, int t_prev, double eta,
              const T* eps, const T* z, T* x) {
  PACKTREE_CHECK(t >= 1 && t <= s.steps() && t_prev >= 0 && t_prev < t);
  const double ab = s.alpha_bar[t - 1];
  const double ab_prev = t_prev == 0 ? 1.0 : s.alpha_bar[t_prev - 1];
  const double sigma =
      eta * std::sqrt((1.0 - ab_prev) / (1.0 - ab)) * std::sqrt(1.0 - ab / ab_prev);
  const T inv_sqrt_ab = static_cast<T>(1.0 / std::sqrt(ab));
  const T sqrt_1mab = static_cast<T>(std::sqrt(1.0 - ab));
  const T sqrt_ab_prev = static_cast<T>(std::sqrt(ab_prev));
  const T dir = static_cast<T>(std::sqrt(std::max(0.0, 1.0 - ab_prev - sigma * sigma)));
  const T sig = static_cast<T>(sigma);
  const size_t n = static_cast<size_t>(rows) * dim;
  for (size_t i = 0; i < n; ++i) {
    const T x0 = (x[i] - sqrt_1mab * eps[i]) * inv_sqrt_ab;
    x[i] = sqrt_ab_prev * x0 + dir * eps[i] + (eta > 0 ? sig * z[i] : T(0));
  }
}

std::vector<int> DdimTimesteps(int total_steps, int steps) {
  PACKTREE_CHECK(steps >= 1 && steps <= total_steps);
  const int stride = total_steps / steps;
  std::vector<int> taus;
  for (int i = steps - 1; i >= 0; --i) taus.push_back(1 + i * stride);
  return taus;
}

namespace {
std::vector<int> TrunkDims(const DenoiserConfig& c) {
  PACKTREE_CHECK_MSG(!c.hidden.empty(), "DenoiserConfig: at least one hidden layer");
  std::vector<int> dims(c.hidden.begin(), c.hidden.end());
  dims.push_back(c.action_dim);
  return dims;
}
}  // namespace

template <typename T>
Denoiser<T>::Denoiser(ParameterStore<T>* store, const std::string& name,
                      const DenoiserConfig& config)
    : config_(config),
      schedule_(DiffusionSchedule::Linear(config.steps, config.beta_start, config.beta_end)),
      embedding_(store->Add(name + ".time_embedding", config.steps, config.time_dim)),
      input_layer_(store, name + ".mlp.0", config.action_dim + config.time_dim + config.context_dim,
                   TrunkDims(config).front()),
      trunk_(store, name + ".mlp.trunk", TrunkDims(config), config.max_rows, Activation::kRelu) {
  PACKTREE_CHECK_MSG(config.max_rows > 0, "DenoiserConfig: set max_rows");
  const size_t in = input_layer_.in(), h0 = input_layer_.out();
  input_.resize(config.max_rows * in);
  dinput_.resize(config.max_rows * in);
  pre0_.resize(config.max_rows * h0);
  post0_.resize(config.max_rows * h0);
  dpost0_.resize(config.max_rows * h0);
  context_bias_.resize(config.max_rows * h0);
  step_bias_.resize(h0);
  row_bias_.resize(h0);
  eps_.resize(static_cast<size_t>(config.max_rows) * config.action_dim);
  noise_.resize(eps_.size());
}

template <typename T>
void Denoiser<T>::Init(Rng& rng, T* params) const {
  InitNormal(embedding_, T(0), T(1), rng, params);
  input_layer_.Init(rng, params);
  trunk_.Init(rng, params);
}

template <typename T>
int64_t Denoiser<T>::Flops(int rows) const {
  return 2LL * rows * input_layer_.in() * input_layer_.out() + trunk_.Flops(rows);
}

template <typename T>
int64_t Denoiser<T>::SampleFlops(int num_states, int num_candidates, int steps) const {
  const int64_t rows = static_cast<int64_t>(num_states) * num_candidates, h0 = input_layer_.out();
  const DenoiserConfig& c = config_;
  return 2LL * num_states * c.context_dim * h0 +
         steps * (2LL * c.time_dim * h0 + 2 * rows * c.action_dim * h0 + trunk_.Flops(rows));
}

template <typename T>
void Denoiser<T>::Predict(const T* params, int rows, const T* x_t, const int* t, const int* context,
                          const T* hbar, T* eps_hat) {
  const DenoiserConfig& c = config_;
  PACKTREE_CHECK_MSG(rows <= c.max_rows, "Denoiser::Predict: rows exceed max_rows");
  const int in = input_layer_.in(), a = c.action_dim, dt = c.time_dim, dc = c.context_dim;
  const T* emb = params + embedding_.offset;
  for (int r = 0; r < rows; ++r) {
    PACKTREE_CHECK(t[r] >= 1 && t[r] <= c.steps);
    T* row = input_.data() + static_cast<size_t>(r) * in;
    std::memcpy(row, x_t + static_cast<size_t>(r) * a, sizeof(T) * a);
    std::memcpy(row + a, emb + static_cast<size_t>(t[r] - 1) * dt, sizeof(T) * dt);
    const int ctx = context ? context[r] : r;
    std::memcpy(row + a + dt, hbar + static_cast<size_t>(ctx) * dc, sizeof(T) * dc);
  }
  const int n0 = rows * input_layer_.out();
  input_layer_.Forward(params, rows, input_.data(), pre0_.data());
  ActivationForward(n0, Activation::kRelu, T(0), pre0_.data(), post0_.data());
  trunk_.Forward(params, rows, post0_.data(), eps_hat);
  t_ = t;
  context_ = context;
  rows_ = rows;
}

template <typename T>
void Denoiser<T>::Backward(const T* params, T* grads, const T* deps, int num_contexts, T* dhbar,
                           T* dx_t) {
  const DenoiserConfig& c = config_;
  const int in = input_layer_.in(), a = c.action_dim, dt = c.time_dim, dc = c.context_dim;
  const int n0 = rows_ * input_layer_.out();
  trunk_.Backward(params, grads, deps, dpost0_.data());
  ActivationBackward(n0, Activation::kRelu, T(0), pre0_.data(), post0_.data(), dpost0_.data(),
                     dpost0_.data());
  input_layer_.Backward(params, grads, rows_, input_.data(), dpost0_.data(), dinput_.data());
  T* demb = grads + embedding_.offset;
  if (dhbar) std::fill(dhbar, dhbar + static_cast<size_t>(num_contexts) * dc, T(0));
  for (int r = 0; r < rows_; ++r) {
    const T* row = dinput_.data() + static_cast<size_t>(r) * in;
    if (dx_t) std::memcpy(dx_t + static_cast<size_t>(r) * a, row, sizeof(T) * a);
    T* e = demb + static_cast<size_t>(t_[r] - 1) * dt;
    for (int d = 0; d < dt; ++d) e[d] += row[a + d];
    if (dhbar) {
      T* h = dhbar + static_cast<size_t>(context_ ? context_[r] : r) * dc;
      for (int d = 0; d < dc; ++d) h[d] += row[a + dt + d];
    }
  }
}

template <typename T>
void Denoiser<T>::SampleStep(const T* params, int num_states, int num_candidates, int t, T* x) {
  const DenoiserConfig& c = config_;
  const int a = c.action_dim, h0 = input_layer_.out();
  const int rows = num_states * num_candidates;
  const T* w0 = params + input_layer_.w().offset;  // rows: [x (a) | E (time) | hbar (context)]
  MatMulBias(1, c.time_dim, h0,
             params + embedding_.offset + static_cast<size_t>(t - 1) * c.time_dim,
             w0 + static_cast<size_t>(a) * h0, static_cast<const T*>(nullptr), step_bias_.data());
  for (int b = 0; b < num_states; ++b) {
    const T* cb = context_bias_.data() + static_cast<size_t>(b) * h0;
    for (int j = 0; j < h0; ++j) row_bias_[j] = cb[j] + step_bias_[j];
    const size_t r0 = static_cast<size_t>(b) * num_candidates;
    MatMulBiasAct(num_candidates, a, h0, x + r0 * a, w0, row_bias_.data(), Activation::kRelu, T(0),
                  post0_.data() + r0 * h0);
  }
  trunk_.Forward(params, rows, post0_.data(), eps_.data());
}

template <typename T>
void Denoiser<T>::Sample(const T* params, int num_states, int num_candidates, const T* hbar,
                         Rng* rngs, T* out, int ddim_steps, double eta) {
  const DenoiserConfig& c = config_;
  const int rows = num_states * num_candidates;
  const int a = c.action_dim, h0 = input_layer_.out();
  PACKTREE_CHECK_MSG(rows <= c.max_rows, "Denoiser::Sample: rows exceed max_rows");
  const size_t per_state = static_cast<size_t>(num_candidates) * a;
  auto draw = [&](T* dst) {
    for (int b = 0; b < num_states; ++b) {
      T* d = dst + b * per_state;
      for (size_t i = 0; i < per_state; ++i) d[i] = static_cast<T>(rngs[b].Normal());
    }
  };
  // hbar W_h + b once per state.
  const T* w0 = params + input_layer_.w().offset;
  MatMulBias(num_states, c.context_dim, h0, hbar, w0 + static_cast<size_t>(a + c.time_dim) * h0,
             params + input_layer_.b().offset, context_bias_.data());
  draw(out);  // x_T ~ N(0, I)
  if (ddim_steps <= 0) {
    for (int t = c.steps; t >= 1; --t) {
      SampleStep(params, num_states, num_candidates, t, out);
      if (t > 1) draw(noise_.data());
      DdpmStep(schedule_, rows, a, t, eps_.data(), noise_.data(), out);
    }
    return;
  }
  const std::vector<int> taus = DdimTimesteps(c.steps, ddim_steps);
  for (size_t i = 0; i < taus.size(); ++i) {
    const int t = taus[i];
    const int t_prev = i + 1 < taus.size() ? taus[i + 1] : 0;
    SampleStep(params, num_states, num_candidates, t, out);
    if (eta > 0) draw(noise_.data());
    DdimStep(schedule_, rows, a, t, t_prev, eta, eps_.data(), noise_.data(), out);
  }
}

template <typename T>
Status Denoiser<T>::TryPredict(const T* params, int rows, const T* x_t, const int* t,
                               const int* context, const T* hbar, T* eps_hat) {
  const DenoiserConfig& c = config_;
  if (rows < 0) return InvalidArgument("Denoiser::Predict: negative rows");
  if (rows > c.max_rows)
    return CapacityExceeded("Denoiser::Predict: " + std::to_string(rows) +
                            " rows exceed max_rows = " + std::to_string(c.max_rows));
  for (int r = 0; r < rows; ++r) {
    if (t[r] < 1 || t[r] > c.steps)
      return InvalidArgument("Denoiser::Predict: row " + std::to_string(r) + " has timestep " +
                             std::to_string(t[r]) + ", outside 1.." + std::to_string(c.steps));
  }
  Predict(params, rows, x_t, t, context, hbar, eps_hat);
  return Status::Ok();
}

template <typename T>
Status Denoiser<T>::TrySample(const T* params, int num_states, int num_candidates, const T* hbar,
                              Rng* rngs, T* out, int ddim_steps, double eta) {
  const DenoiserConfig& c = config_;
  if (num_states < 0 || num_candidates < 0)
    return InvalidArgument("Denoiser::Sample: negative num_states or num_candidates");
  const int64_t rows = static_cast<int64_t>(num_states) * num_candidates;
  if (rows > c.max_rows)
    return CapacityExceeded(
        "Denoiser::Sample: " + std::to_string(rows) +
        " rows (states x candidates) exceed max_rows = " + std::to_string(c.max_rows));
  if (ddim_steps < 0 || ddim_steps > c.steps)
    return InvalidArgument("Denoiser::Sample: ddim_steps " + std::to_string(ddim_steps) +
                           " outside 0.." + std::to_string(c.steps));
  Sample(params, num_states, num_candidates, hbar, rngs, out, ddim_steps, eta);
  return Status::Ok();
}

#define PACKTREE_INSTANTIATE(T)                                                               \
  template void DiffusionQSample<T>(const DiffusionSchedule&, int, int, const int*, const T*, \
                                    const T*, T*);                                            \
  template void DiffusionReverseMean<T>(const DiffusionSchedule&, int, int, int, const T*,    \
                                        const T*, T*);                                        \
  template void DdpmStep<T>(const DiffusionSchedule&, int, int, int, const T*, const T*, T*); \
  template void DdimStep<T>(const DiffusionSchedule&, int, int, int, int, double, const T*,   \
                            const T*, T*);                                                    \
  template class Denoiser<T>;
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels
