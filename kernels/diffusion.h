// DDPM denoiser for candidate placements (paper section 3.4).
//
// Schedule: beta_t linear from beta_start to beta_end over t = 1..T; alpha_t = 1 - beta_t;
// alpha_bar_t = prod_{s<=t} alpha_s. (The paper's q(x_t | x_0) writes alpha_t where the DDPM
// closed form needs alpha_bar_t; we use the DDPM form N(sqrt(alpha_bar_t) x_0, (1-alpha_bar_t) I).)
//
// Denoiser: eps_theta(x_t, t, hbar) = MLP([x_t, E[t], hbar]) with a learned time embedding
// E (T x time_dim, initialised N(0, 1)) and ReLU hidden layers. Parameters
// "<name>.time_embedding", the first layer "<name>.mlp.0.{w,b}" ((action + time + context) x
// hidden[0]) and the rest "<name>.mlp.trunk.<l>.{w,b}". Sampling splits the first layer:
// hbar W_h + b is computed once per state and E[t] W_t once per step, so each candidate row only
// pays for x_t W_x (same function, other rounding than Predict).
//
// Sampling draws every random number from one generator per state (Rng rngs[b]), row-major over
// that state's N_a candidates, so the result does not depend on how the batch is split.
#pragma once

#include <string>
#include <vector>

#include "core/random.h"
#include "core/status.h"
#include "kernels/linear.h"
#include "kernels/parameter_store.h"

namespace packtree::kernels {

struct DiffusionSchedule {
  // Index t - 1 for t = 1..T.
  std::vector<double> beta, alpha, alpha_bar;
  int steps() const { return static_cast<int>(beta.size()); }
  static DiffusionSchedule Linear(int steps, double beta_start = 1e-4, double beta_end = 0.02);
};

// x_t (rows x dim) = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) noise, t[r] in 1..T per row.
template <typename T>
void DiffusionQSample(const DiffusionSchedule& s, int rows, int dim, const int* t, const T* x0,
                      const T* noise, T* x_t);

// mu_theta (rows x dim) = (x_t - beta_t / sqrt(1 - alpha_bar_t) eps) / sqrt(alpha_t).
template <typename T>
void DiffusionReverseMean(const DiffusionSchedule& s, int rows, int dim, int t, const T* x_t,
                          const T* eps, T* mean);

// One ancestral DDPM step t -> t-1 in place: x = mu + sigma_t z with the posterior variance
// sigma_t^2 = beta_t (1 - alpha_bar_{t-1}) / (1 - alpha_bar_t); at t = 1, x = mu (z unused).
template <typename T>
void DdpmStep(const DiffusionSchedule& s, int rows, int dim, int t, const T* eps, const T* z, T* x);

// One DDIM step t -> t_prev (t_prev = 0 ends at x_0) in place, with eta scaling the noise
// (eta = 0: deterministic). z is read only when eta > 0.
template <typename T>
void DdimStep(const DiffusionSchedule& s, int rows, int dim, int t, int t_prev, double eta,
              const T* eps, const T* z, T* x);

// The DDIM time steps for `steps` <= T evenly spaced steps, descending, e.g. T=100, 10 ->
// {91, 81, ..., 1}.
std::vector<int> DdimTimesteps(int total_steps, int steps);

struct DenoiserConfig {
  int action_dim = 6;    // placement (x, y, z, l, w, h), normalised by the caller
  int context_dim = 64;  // width of hbar
  int time_dim = 32;     // D_t
  int steps = 1000;      // T (with 1e-4..0.02, alpha_bar_T = 4e-5; at T = 100 it is 0.37)
  std::vector<int> hidden = {128, 128};
  double beta_start = 1e-4;
  double beta_end = 0.02;
  int max_rows = 0;  // capacity: rows per Predict / Sample call (B * N_a)
};

template <typename T>
class Denoiser {
 public:
  Denoiser(ParameterStore<T>* store, const std::string& name, const DenoiserConfig& config);
  void Init(Rng& rng, T* params) const;  // E ~ N(0, 1), Glorot MLP
  const DenoiserConfig& config() const { return config_; }
  const DiffusionSchedule& schedule() const { return schedule_; }
  int64_t Flops(int rows) const;  // of one Predict
  int64_t SampleFlops(int num_states, int num_candidates, int steps) const;

  // eps_hat (rows x action_dim) for x_t (rows x action_dim), t (rows, 1..T), context row
  // context[r] of hbar (B x context_dim) (context null: row r uses hbar row r).
  // t, context and hbar must stay unchanged until Backward.
  void Predict(const T* params, int rows, const T* x_t, const int* t, const int* context,
               const T* hbar, T* eps_hat);
  // deps (rows x action_dim) of the last Predict -> grads (MLP and E, accumulate); dhbar
  // (num_contexts x context_dim, written; may be null); dx_t (may be null).
  void Backward(const T* params, T* grads, const T* deps, int num_contexts, T* dhbar, T* dx_t);

  // Ancestral sampling (ddim_steps = 0) or DDIM (ddim_steps > 0, eta) of num_candidates
  // placements per state: out (num_states * num_candidates x action_dim), state b's rows first
  // to last. rngs: one generator per state. hbar (num_states x context_dim).
  void Sample(const T* params, int num_states, int num_candidates, const T* hbar, Rng* rngs, T* out,
              int ddim_steps = 0, double eta = 0.0);

  // Predict and Sample abort beyond max_rows (a programmer error of a caller that sized the
  // denoiser for its own batches). For sizes from outside (a C API, a Python module) the Try
  // versions check first and return kCapacityExceeded (rows beyond max_rows) or
  // kInvalidArgument (negative counts, a timestep outside 1..steps, ddim_steps outside
  // 0..steps); on an error nothing is computed.
  Status TryPredict(const T* params, int rows, const T* x_t, const int* t, const int* context,
                    const T* hbar, T* eps_hat);
  Status TrySample(const T* params, int num_states, int num_candidates, const T* hbar, Rng* rngs,
                   T* out, int ddim_steps = 0, double eta = 0.0);

 private:
  // eps_ (rows x action_dim) = eps_theta(x, t, hbar) with the split first layer.
  void SampleStep(const T* params, int num_states, int num_candidates, int t, T* x);

  DenoiserConfig config_;
  DiffusionSchedule schedule_;
  ParamSlice embedding_;
  Linear<T> input_layer_;                 // [x_t | E[t] | hbar] -> hidden[0]
  Mlp<T> trunk_;                          // ReLU(hidden[0]) -> ... -> action_dim
  std::vector<T> input_;                  // (max_rows x in) [x_t | E[t] | hbar]
  std::vector<T> dinput_;                 // (max_rows x in)
  std::vector<T> pre0_, post0_, dpost0_;  // (max_rows x hidden[0])
  std::vector<T> context_bias_;           // (max_rows x hidden[0]) sampling: hbar W_h + b
  std::vector<T> step_bias_, row_bias_;   // (hidden[0]) sampling: E[t] W_t, and its sum
  std::vector<T> eps_, noise_;            // sampling scratch (max_rows x action_dim)
  const int* t_ = nullptr;
  const int* context_ = nullptr;
  int rows_ = 0;
};

}  // namespace packtree::kernels
