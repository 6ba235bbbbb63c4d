// Network kernel benchmarks (issue 5). Reference-size policy: 64 features, one SW-GAN layer,
// 131 node slots of which a typical state has 30 packed items + 40 candidates + 1 incoming
// item valid (71 rows; padding is never computed). Threads split the batch outside the
// kernels: with T threads each thread runs its own workspace on batch / T states.
//
// Counters: items_per_second = decisions (or samples, or rows) per second over all threads;
// GFLOP/s = counted multiply-adds x 2 of the kernels per second. Single-thread rates are per
// CPU second (robust on a shared machine); the 2-thread runs use wall-clock time.
// Run: build-kernels/tests/benchmark/kernels_bench --benchmark_repetitions=5
//      --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <vector>

#include "core/random.h"
#include "kernels/attention.h"
#include "kernels/diffusion.h"
#include "kernels/linear.h"
#include "kernels/losses.h"
#include "kernels/optimizer.h"
#include "kernels/parameter_store.h"
#include "kernels/policy.h"
#include "kernels/sw_gan.h"
#include "tests/kernels/synthetic_batch.h"

namespace packtree::kernels {
namespace {

constexpr int kItems = 30, kCandidates = 40, kSlots = 131;
constexpr int kNodes = kItems + kCandidates + 1;

// encoder: 0 = SW-GAN (the default network), 1 = the PCT reference encoder.
PolicyEncoder EncoderArg(int64_t arg) {
  return arg == 0 ? PolicyEncoder::kSwGan : PolicyEncoder::kReference;
}

PolicyConfig BenchConfig(int states, PolicyEncoder encoder = PolicyEncoder::kSwGan) {
  PolicyConfig c = testing::SizedPolicyConfig(encoder, states, kNodes, kCandidates);
  c.max_nodes_per_state = kSlots;
  return c;
}

// Shared parameters (read-only during the benchmarks), one set per encoder.
const ParameterStore<float>& SharedParams(PolicyEncoder encoder = PolicyEncoder::kSwGan) {
  auto make = [](PolicyEncoder e) {
    auto* s = new ParameterStore<float>;
    PolicyNetwork<float> net(s, "policy", BenchConfig(1, e));
    s->Finalize();
    Rng rng(1);
    net.Init(rng, s->data());
    return s;
  };
  static const ParameterStore<float>* sw = make(PolicyEncoder::kSwGan);
  static const ParameterStore<float>* ref = make(PolicyEncoder::kReference);
  return encoder == PolicyEncoder::kSwGan ? *sw : *ref;
}

void SetRates(benchmark::State& state, int64_t items_per_iter, int64_t flops_per_iter) {
  state.SetItemsProcessed(state.iterations() * items_per_iter);
  state.counters["GFLOP/s"] = benchmark::Counter(
      static_cast<double>(flops_per_iter) * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
}

void BM_PolicyForward(benchmark::State& state) {
  const int batch = static_cast<int>(state.range(0)) / state.threads();
  const PolicyEncoder encoder = EncoderArg(state.range(1));
  const ParameterStore<float>& params = SharedParams(encoder);
  ParameterStore<float> layout;  // same layout; only the workspace of `net` is used
  PolicyNetwork<float> net(&layout, "policy", BenchConfig(batch, encoder));
  testing::SyntheticBatch<float> sb(BenchConfig(batch), batch, kItems, kCandidates,
                                    100 + state.thread_index(), 5);
  std::vector<float> logp(sb.cand_offsets.back()), values(batch);
  for (auto _ : state) {
    net.Forward(params.data(), sb.batch, logp.data(), values.data(), false);
    benchmark::DoNotOptimize(logp.data());
  }
  SetRates(state, batch, net.Flops(sb.batch));
  state.counters["params"] = benchmark::Counter(params.size(), benchmark::Counter::kAvgThreads);
}
BENCHMARK(BM_PolicyForward)
    ->ArgNames({"batch", "encoder"})
    ->Args({1, 0})
    ->Args({64, 0})
    ->Args({1024, 0})
    ->Args({64, 1});
BENCHMARK(BM_PolicyForward)
    ->ArgNames({"batch", "encoder"})
    ->Args({64, 0})
    ->Args({1024, 0})
    ->Threads(2)
    ->UseRealTime();

// Training step of one minibatch (forward with the kept activations, PPO + value loss,
// backward into a per-thread gradient buffer); items_per_second = samples/s.
void BM_PolicyForwardBackward(benchmark::State& state) {
  const int batch = static_cast<int>(state.range(0)) / state.threads();
  const PolicyEncoder encoder = EncoderArg(state.range(1));
  const ParameterStore<float>& params = SharedParams(encoder);
  ParameterStore<float> local;  // per-thread gradient buffer of the same layout
  PolicyNetwork<float> net(&local, "policy", BenchConfig(batch, encoder));
  local.Finalize();
  testing::SyntheticBatch<float> sb(BenchConfig(batch), batch, kItems, kCandidates,
                                    200 + state.thread_index(), 5);
  const int cands = sb.cand_offsets.back();
  std::vector<float> logp(cands), values(batch), dlogp(cands), dv(batch), old(batch), adv(batch),
      ret(batch);
  std::vector<int> actions(batch, 0);
  Rng rng(3);
  for (int b = 0; b < batch; ++b) {
    adv[b] = static_cast<float>(rng.Normal());
    ret[b] = static_cast<float>(rng.Normal());
  }
  net.Forward(params.data(), sb.batch, logp.data(), values.data(), false);
  for (int b = 0; b < batch; ++b) old[b] = logp[sb.cand_offsets[b]] - 0.05f;
  for (auto _ : state) {
    net.Forward(params.data(), sb.batch, logp.data(), values.data(), true);
    PpoLoss(batch, sb.cand_offsets.data(), logp.data(), sb.mask.data(), actions.data(), old.data(),
            adv.data(), PpoConfig(), dlogp.data());
    ValueLoss(batch, values.data(), ret.data(), static_cast<const float*>(nullptr), 0.0, dv.data());
    local.ZeroGrad();
    net.Backward(params.data(), local.grad(), dlogp.data(), dv.data());
    benchmark::DoNotOptimize(local.grad());
  }
  // Backward is counted as twice the forward's arithmetic (the usual convention).
  SetRates(state, batch, 3 * net.Flops(sb.batch));
}
BENCHMARK(BM_PolicyForwardBackward)->ArgNames({"batch", "encoder"})->Args({320, 0})->Args({320, 1});
BENCHMARK(BM_PolicyForwardBackward)
    ->ArgNames({"batch", "encoder"})
    ->Args({320, 0})
    ->Threads(2)
    ->UseRealTime();

// The matrix-product peak at the policy's shapes: (64 states x 71 nodes) x 64 times 64 x 64.
void BM_EigenGemm(benchmark::State& state) {
  const int rows = 64 * kNodes, in = static_cast<int>(state.range(0)), out = 64;
  using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Mat x = Mat::Random(rows, in), w = Mat::Random(in, out), y(rows, out);
  for (auto _ : state) {
    y.noalias() = x * w;
    benchmark::DoNotOptimize(y.data());
  }
  SetRates(state, rows, 2LL * rows * in * out);
}
BENCHMARK(BM_EigenGemm)->ArgName("in")->Arg(64)->Arg(128);

void BM_MatMulBias(benchmark::State& state) {
  const int rows = 64 * kNodes, in = static_cast<int>(state.range(0)), out = 64;
  Rng rng(4);
  std::vector<float> x(rows * in), w(in * out), b(out), y(rows * out);
  for (auto& v : x) v = static_cast<float>(rng.NextDouble());
  for (auto& v : w) v = static_cast<float>(rng.NextDouble());
  for (auto _ : state) {
    MatMulBias(rows, in, out, x.data(), w.data(), b.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
  SetRates(state, rows, 2LL * rows * in * out);
}
BENCHMARK(BM_MatMulBias)->ArgName("in")->Arg(64)->Arg(128);

// Backward of one linear layer at the policy's shapes: dW += x^T dy, db, dx = dy W^T.
void BM_LinearBackward(benchmark::State& state) {
  const int rows = 64 * kNodes, in = static_cast<int>(state.range(0));
  const int out = static_cast<int>(state.range(1));
  Rng rng(4);
  std::vector<float> x(rows * in), w(in * out), dy(rows * out), dx(rows * in), dw(in * out),
      db(out);
  for (auto& v : x) v = static_cast<float>(rng.NextDouble());
  for (auto& v : w) v = static_cast<float>(rng.NextDouble());
  for (auto& v : dy) v = static_cast<float>(rng.NextDouble());
  for (auto _ : state) {
    LinearBackward(rows, in, out, x.data(), w.data(), dy.data(), dx.data(), dw.data(), db.data());
    benchmark::DoNotOptimize(dx.data());
  }
  SetRates(state, rows, 4LL * rows * in * out);
}
BENCHMARK(BM_LinearBackward)->ArgNames({"in", "out"})->Args({64, 128})->Args({128, 64});

void BM_SwGanForward(benchmark::State& state) {
  const int batch = 64;
  SwGanConfig c;
  c.max_rows = batch * kNodes;
  c.max_nodes_per_state = kSlots;
  ParameterStore<float> store;
  SwGanLayer<float> layer(&store, "gan", c);
  store.Finalize();
  Rng rng(5);
  layer.Init(rng, store.data());
  std::vector<int> off(batch + 1);
  for (int b = 0; b <= batch; ++b) off[b] = b * kNodes;
  std::vector<float> h(c.max_rows * 64), p(c.max_rows * 3), out(c.max_rows * 64);
  for (auto& v : h) v = static_cast<float>(rng.Normal());
  for (auto& v : p) v = static_cast<float>(10 * rng.NextDouble());
  for (auto _ : state) {
    layer.Forward(store.data(), batch, off.data(), h.data(), p.data(), out.data(), false);
    benchmark::DoNotOptimize(out.data());
  }
  SetRates(state, batch, layer.Flops(batch, off.data()));
}
BENCHMARK(BM_SwGanForward);

void BM_AttentionEncoderForward(benchmark::State& state) {
  const int batch = 64;
  AttentionEncoderConfig c;
  c.max_rows = batch * kNodes;
  c.max_nodes_per_state = kSlots;
  ParameterStore<float> store;
  AttentionEncoder<float> enc(&store, "enc", c);
  store.Finalize();
  Rng rng(6);
  enc.Init(rng, store.data());
  std::vector<int> off(batch + 1);
  for (int b = 0; b <= batch; ++b) off[b] = b * kNodes;
  std::vector<float> h(c.max_rows * 64), out(c.max_rows * 64);
  for (auto& v : h) v = static_cast<float>(rng.Normal());
  for (auto _ : state) {
    enc.Forward(store.data(), batch, off.data(), h.data(), out.data(), false);
    benchmark::DoNotOptimize(out.data());
  }
  SetRates(state, batch, enc.Flops(batch, off.data()));
}
BENCHMARK(BM_AttentionEncoderForward);

// One decision's candidates: N_a = 64 placements denoised in one batched call.
void BM_DenoiserSample(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  DenoiserConfig c;
  c.max_rows = 64;
  ParameterStore<float> store;
  Denoiser<float> den(&store, "den", c);
  store.Finalize();
  Rng rng(7);
  den.Init(rng, store.data());
  std::vector<float> hbar(64), out(64 * c.action_dim);
  for (auto& v : hbar) v = static_cast<float>(rng.Normal());
  Rng sample_rng(8);
  for (auto _ : state) {
    den.Sample(store.data(), 1, 64, hbar.data(), &sample_rng, out.data(), steps);
    benchmark::DoNotOptimize(out.data());
  }
  SetRates(state, 1, den.SampleFlops(1, 64, steps));
}
BENCHMARK(BM_DenoiserSample)->ArgName("ddim_steps")->Arg(10)->Unit(benchmark::kMicrosecond);

void BM_AdamStep(benchmark::State& state) {
  ParameterStore<float> store;
  PolicyNetwork<float> net(&store, "policy", BenchConfig(1));
  store.Finalize();
  Rng rng(9);
  net.Init(rng, store.data());
  for (int i = 0; i < store.size(); ++i) store.grad()[i] = static_cast<float>(rng.Normal());
  AdamConfig c;
  c.max_grad_norm = 1e9;  // measure the norm pass without rescaling
  Adam<float> adam(store.size(), c);
  for (auto _ : state) {
    adam.Step(store.data(), store.grad());
    benchmark::DoNotOptimize(store.data());
  }
  SetRates(state, store.size(), 0);
}
BENCHMARK(BM_AdamStep);

}  // namespace
}  // namespace packtree::kernels
