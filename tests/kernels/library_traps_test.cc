// The kernels as a library (a C API, a Python module): sizes from outside come back as a Status
// through the Try entry points instead of aborting, and the fast paths run on a thread with a
// small stack (their scratch is on the heap, not on the stack).
//  - TryForward / TrySample / TryPredict: the error code for each capacity and malformed input,
//    and on a batch that fits, outputs bit-identical to Forward / Sample / Predict.
//  - a LinearBackward whose W^T copy (128 x 128 floats = 64 KiB) and padded column tail used to
//    live on the stack, run on a thread with a 64 KiB stack: bit-identical to the main thread.
#include <gtest/gtest.h>
#include <pthread.h>

#include <cstring>
#include <vector>

#include "core/status.h"
#include "kernels/diffusion.h"
#include "kernels/linear.h"
#include "kernels/policy.h"
#include "tests/kernels/synthetic_batch.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::ExpectBitwiseEqual;
using testing::SyntheticBatch;

TEST(LibraryTrapsTest, PolicyTryForwardReportsCapacityAndMatchesForward) {
  for (PolicyEncoder encoder : {PolicyEncoder::kSwGan, PolicyEncoder::kReference}) {
    // Room for 3 states of 20 nodes and 10 candidates each.
    const PolicyConfig c = testing::SizedPolicyConfig(encoder, 3, 20, 10);
    ParameterStore<float> store;
    PolicyNetwork<float> net(&store, "policy", c);
    store.Finalize();
    Rng rng(5);
    net.Init(rng, store.data());
    std::vector<float> logp(200), v(8), logp2(200), v2(8);

    SyntheticBatch<float> fits(c, 3, 9, 10, 7);
    for (bool keep : {false, true}) {
      ASSERT_TRUE(net.CheckBatch(fits.batch, keep).ok());
      ASSERT_TRUE(net.TryForward(store.data(), fits.batch, logp.data(), v.data(), keep).ok());
      net.Forward(store.data(), fits.batch, logp2.data(), v2.data(), keep);
      ExpectBitwiseEqual(logp.data(), logp2.data(), 30, "log_probs");
      ExpectBitwiseEqual(v.data(), v2.data(), 3, "values");
    }

    SyntheticBatch<float> states(c, 4, 2, 2, 7);  // 4 states > max_states = 3
    Status st = net.TryForward(store.data(), states.batch, logp.data(), v.data(), false);
    EXPECT_EQ(st.code(), StatusCode::kCapacityExceeded);
    EXPECT_NE(st.message().find("max_states"), std::string::npos) << st.message();

    SyntheticBatch<float> nodes(c, 1, 15, 10, 7);  // 26 nodes > max_nodes_per_state = 20
    st = net.TryForward(store.data(), nodes.batch, logp.data(), v.data(), false);
    EXPECT_EQ(st.code(), StatusCode::kCapacityExceeded);
    EXPECT_NE(st.message().find("max_nodes_per_state"), std::string::npos) << st.message();

    SyntheticBatch<float> cands(c, 1, 2, 11, 7);  // 11 candidates: fits max_candidates = 30,
    EXPECT_TRUE(net.CheckBatch(cands.batch, false).ok());  // nodes 14 fit too
    SyntheticBatch<float> many(c, 3, 1, 15, 7);            // 45 candidates > 30
    st = net.CheckBatch(many.batch, false);
    EXPECT_EQ(st.code(), StatusCode::kCapacityExceeded);
    EXPECT_NE(st.message().find("max_candidates"), std::string::npos) << st.message();

    // A candidate row outside its state, and decreasing offsets.
    SyntheticBatch<float> bad(c, 2, 3, 2, 7);
    bad.cand_rows[0] = bad.node_offsets[2] - 1;
    EXPECT_EQ(net.CheckBatch(bad.batch, false).code(), StatusCode::kInvalidArgument);
    SyntheticBatch<float> order(c, 2, 3, 2, 7);
    order.node_offsets[1] = order.node_offsets[2] + 1;
    EXPECT_EQ(net.CheckBatch(order.batch, false).code(), StatusCode::kInvalidArgument);
  }
}

TEST(LibraryTrapsTest, PolicyTryForwardChecksPairsOnlyForTraining) {
  PolicyConfig c = testing::SizedPolicyConfig(PolicyEncoder::kSwGan, 2, 20, 10);
  c.max_pairs = 100;  // one state of 10 nodes
  ParameterStore<float> store;
  PolicyNetwork<float> net(&store, "policy", c);
  store.Finalize();
  SyntheticBatch<float> sb(c, 2, 4, 5, 3);  // 2 states of 10 nodes: 200 pairs
  EXPECT_TRUE(net.CheckBatch(sb.batch, false).ok());
  const Status st = net.CheckBatch(sb.batch, true);
  EXPECT_EQ(st.code(), StatusCode::kCapacityExceeded);
  EXPECT_NE(st.message().find("max_pairs"), std::string::npos) << st.message();
}

TEST(LibraryTrapsTest, DenoiserTryEntryPoints) {
  DenoiserConfig c;
  c.steps = 20;
  c.max_rows = 12;
  ParameterStore<float> store;
  Denoiser<float> den(&store, "den", c);
  store.Finalize();
  Rng init(2);
  den.Init(init, store.data());
  std::vector<float> hbar(4 * 64, 0.25f), out(13 * 6), out2(13 * 6);

  Rng rngs[4] = {Rng(1, 0), Rng(1, 1), Rng(1, 2), Rng(1, 3)};
  EXPECT_EQ(den.TrySample(store.data(), 4, 4, hbar.data(), rngs, out.data()).code(),
            StatusCode::kCapacityExceeded);  // 16 rows > 12
  EXPECT_EQ(den.TrySample(store.data(), 3, 4, hbar.data(), rngs, out.data(), 21).code(),
            StatusCode::kInvalidArgument);  // ddim_steps > steps
  EXPECT_EQ(den.TrySample(store.data(), -1, 4, hbar.data(), rngs, out.data()).code(),
            StatusCode::kInvalidArgument);
  ASSERT_TRUE(den.TrySample(store.data(), 3, 4, hbar.data(), rngs, out.data(), 5).ok());
  Rng again[3] = {Rng(1, 0), Rng(1, 1), Rng(1, 2)};
  den.Sample(store.data(), 3, 4, hbar.data(), again, out2.data(), 5);
  ExpectBitwiseEqual(out.data(), out2.data(), 12 * 6, "samples");

  std::vector<float> x(13 * 6, 0.5f);
  std::vector<int> t(13, 3);
  EXPECT_EQ(
      den.TryPredict(store.data(), 13, x.data(), t.data(), nullptr, hbar.data(), out.data()).code(),
      StatusCode::kCapacityExceeded);
  t[1] = 0;
  EXPECT_EQ(
      den.TryPredict(store.data(), 4, x.data(), t.data(), nullptr, hbar.data(), out.data()).code(),
      StatusCode::kInvalidArgument);
}

// LinearBackward with in = out = 128 (W^T is 64 KiB) and a 7-column output for the padded tail.
struct BackwardJob {
  int rows, in, out;
  std::vector<float> x, w, dy, dx, dw, db;
  BackwardJob(int r, int i, int o) : rows(r), in(i), out(o) {
    Rng rng(static_cast<uint64_t>(r * 1000 + i * 10 + o));
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (auto& e : v) e = static_cast<float>(rng.NextDouble() - 0.5);
    };
    fill(x, static_cast<size_t>(rows) * in);
    fill(w, static_cast<size_t>(in) * out);
    fill(dy, static_cast<size_t>(rows) * out);
    dx.assign(static_cast<size_t>(rows) * in, 0.f);
    dw.assign(static_cast<size_t>(in) * out, 0.f);
    db.assign(out, 0.f);
  }
  void Run() {
    LinearBackward(rows, in, out, x.data(), w.data(), dy.data(), dx.data(), dw.data(), db.data());
    std::vector<float> y(static_cast<size_t>(rows) * out);
    MatMulBias(rows, in, out, x.data(), w.data(), db.data(), y.data());
    dy = y;  // keeps the forward product's result for the comparison
  }
};

void* RunJobs(void* arg) {
  for (BackwardJob& job : *static_cast<std::vector<BackwardJob>*>(arg)) job.Run();
  return nullptr;
}

TEST(LibraryTrapsTest, FastPathsRunOnASmallThreadStack) {
  auto make = [] {
    return std::vector<BackwardJob>{BackwardJob(33, 128, 128), BackwardJob(17, 100, 7),
                                    BackwardJob(9, 64, 65)};
  };
  std::vector<BackwardJob> main_jobs = make(), small_jobs = make();
  RunJobs(&main_jobs);
  pthread_attr_t attr;
  ASSERT_EQ(pthread_attr_init(&attr), 0);
  ASSERT_EQ(pthread_attr_setstacksize(&attr, 64 * 1024), 0);
  pthread_t thread;
  ASSERT_EQ(pthread_create(&thread, &attr, RunJobs, &small_jobs), 0);
  ASSERT_EQ(pthread_join(thread, nullptr), 0);
  pthread_attr_destroy(&attr);
  for (size_t j = 0; j < main_jobs.size(); ++j) {
    ExpectBitwiseEqual(small_jobs[j].dx.data(), main_jobs[j].dx.data(), main_jobs[j].dx.size(),
                       "dx");
    ExpectBitwiseEqual(small_jobs[j].dw.data(), main_jobs[j].dw.data(), main_jobs[j].dw.size(),
                       "dw");
    ExpectBitwiseEqual(small_jobs[j].dy.data(), main_jobs[j].dy.data(), main_jobs[j].dy.size(),
                       "y");
  }
}

}  // namespace
}  // namespace packtree::kernels
