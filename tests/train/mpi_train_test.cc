// Data-parallel training under mpirun (label mpi, docs/cluster.md): `packtree train` launched on 2
// ranks (and 1) with a tiny config. What it proves: one rank is the single process bit for bit;
// 2 ranks rerun and resume bit-identically; the validation split over the ranks gives the single
// process's figure; the checksum catches ranks that drift apart (so a clean run with
// checksum_every = 1 proves the ranks held the same parameters after every update); a killed or
// hung rank ends the job with a non-zero exit and a message naming it, and the last checkpoint
// resumes to the uninterrupted run's parameters.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "model/checkpoint.h"
#include "tests/train/trainer_test_util.h"

namespace packtree::train {
namespace {

using model::LoadCheckpoint;
using testing::Dir;
using testing::LogWithoutTimes;

// The tiny config of the trainer tests on 8 slots (4 per rank), 1 thread per rank, the checksum
// after every update, a 5 s watchdog.
std::string TinyConfigFile() {
  static const std::string path = [] {
    const std::string p = Dir("mpi_tiny.json");
    std::ofstream(p) << R"({"setting": "pct-s1", "num_envs": 8, "horizon": 8, "epochs": 2,
      "minibatch": 16, "val_sequences": 8, "val_every": 2, "checkpoint_every": 2,
      "warm_updates": 2, "dim": 16, "embed_hidden": 16, "ff_hidden": 32, "value_hidden": 32,
      "steps": 384, "threads": 1, "lr_decay_begin": 64, "lr_decay_end": 320,
      "checksum_every": 1, "mpi_timeout_s": 5})";
    return p;
  }();
  return path;
}

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr of every rank
};

// `packtree train` with the tiny config into `out`, on `ranks` ranks (0: no launcher), with the
// extra arguments and environment assignments.
// "mpirun ... -np R " (R = 0: no launcher, "").
std::string Launcher(int ranks) {
  if (ranks == 0) return "";
  return std::string(PACKTREE_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " +
         std::to_string(ranks) + " ";
}

RunResult Train(int ranks, const std::string& out, const std::string& args = "",
                const std::string& env = "") {
  const std::string packtree = std::string(std::getenv("PACKTREE_BINARY_DIR")) + "/tools/packtree";
  const std::string launcher = Launcher(ranks);
  const std::string log = out + ".output";
  const std::string cmd = env + " " + launcher + packtree + " train --config " + TinyConfigFile() +
                          " --test-count 0 --out " + out + " " + args + " > " + log + " 2>&1";
  RunResult r;
  const int status = std::system(cmd.c_str());
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  return r;
}

// Parameters and both Adam moments, bit for bit.
void ExpectSameTraining(const std::string& a, const std::string& b) {
  auto ca = LoadCheckpoint(a + "/checkpoint_last.h5");
  auto cb = LoadCheckpoint(b + "/checkpoint_last.h5");
  ASSERT_TRUE(ca.ok()) << ca.status().ToString();
  ASSERT_TRUE(cb.ok()) << cb.status().ToString();
  EXPECT_EQ(ca->updates, cb->updates);
  EXPECT_EQ(ca->params, cb->params);
  EXPECT_EQ(ca->adam_m, cb->adam_m);
  EXPECT_EQ(ca->adam_v, cb->adam_v);
  EXPECT_EQ(LogWithoutTimes(a + "/train_log.csv"), LogWithoutTimes(b + "/train_log.csv"));
}

// The log's validation column (6th) of every row.
std::string ValidationColumn(const std::string& dir) {
  std::ifstream in(dir + "/train_log.csv");
  std::string line, out;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string field;
    for (int k = 0; k < 6 && std::getline(ss, field, ','); ++k) {
    }
    out += field + "\n";
  }
  return out;
}

TEST(MpiTrain, OneRankIsTheSingleProcess) {
  const std::string single = Dir("mpi_single"), one = Dir("mpi_one");
  ASSERT_EQ(Train(0, single).exit_code, 0);
  const RunResult r = Train(1, one);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ExpectSameTraining(single, one);
  EXPECT_TRUE(std::filesystem::exists(one + "/replay.h5"));
}

// The two reduction algorithms (train/distributed.h) sum along the same tree: the same bits, on 2
// ranks (one halving round each way) and on 4 (two), where the halving rounds really differ from
// the all-to-all's segments.
TEST(MpiTrain, HalvingAndAllToAllReductionsTrainTheSameBits) {
  for (int ranks : {2, 4}) {
    const std::string n = std::to_string(ranks);
    const std::string halving = Dir("mpi_halving" + n), alltoall = Dir("mpi_alltoall" + n);
    const RunResult h = Train(ranks, halving);
    ASSERT_EQ(h.exit_code, 0) << h.output;
    EXPECT_NE(h.output.find(n + " rank(s) x 1 thread(s), kernels"), std::string::npos) << h.output;
    EXPECT_NE(h.output.find("reduction halving"), std::string::npos) << h.output;
    const RunResult a = Train(ranks, alltoall, "", "PACKTREE_REDUCTION=alltoall");
    ASSERT_EQ(a.exit_code, 0) << a.output;
    EXPECT_NE(a.output.find("reduction alltoall"), std::string::npos) << a.output;
    ExpectSameTraining(halving, alltoall);
  }
  const RunResult bad = Train(0, Dir("mpi_bad_reduction"), "", "PACKTREE_REDUCTION=ring");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("PACKTREE_REDUCTION=ring: expected auto, halving or alltoall"),
            std::string::npos)
      << bad.output;
}

// `packtree bench allreduce` on 2 ranks: a row per algorithm and size, times that are times.
TEST(MpiTrain, BenchAllReduceTimesBothAlgorithms) {
  const std::string out = Dir("mpi_bench.json");
  const std::string cmd = Launcher(2) + std::getenv("PACKTREE_BINARY_DIR") +
                          "/tools/packtree bench allreduce --reps 5 --floats 1000 --json > " + out;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(out);
  const nlohmann::json rows = nlohmann::json::parse(in);
  ASSERT_EQ(rows.size(), 4u) << rows.dump();
  std::vector<std::string> seen;
  for (const auto& row : rows) {
    seen.push_back(row["algorithm"].get<std::string>() + "/" +
                   std::to_string(row["floats"].get<int64_t>()));
    EXPECT_EQ(row["ranks"], 2);
    EXPECT_GT(row["median_us"].get<double>(), 0.0);
    EXPECT_GE(row["p90_us"].get<double>(), row["median_us"].get<double>());
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"halving/16", "halving/1000", "alltoall/16",
                                            "alltoall/1000"}));
}

TEST(MpiTrain, TwoRanksRerunBitIdenticalWithAnyThreadsAndWritePerRankFiles) {
  const std::string a = Dir("mpi_two_a"), b = Dir("mpi_two_b"), single = Dir("mpi_two_single");
  const RunResult ra = Train(2, a);
  ASSERT_EQ(ra.exit_code, 0) << ra.output;  // checksum_every = 1: same parameters on both ranks
  ASSERT_EQ(Train(2, b).exit_code, 0);
  ExpectSameTraining(a, b);
  // Each rank's threads do not change a bit either (the fixed chunks inside a rank).
  const std::string c = Dir("mpi_two_threads");
  ASSERT_EQ(Train(2, c, "--set threads=2").exit_code, 0);
  ExpectSameTraining(a, c);
  for (const char* f : {"/replay_rank0.h5", "/replay_rank1.h5", "/train_log.csv"})
    EXPECT_TRUE(std::filesystem::exists(a + f)) << f;
  EXPECT_FALSE(std::filesystem::exists(a + "/replay.h5"));
  // Each rank's file is valid alone, and `packtree replay verify FOLDER` takes the set.
  const std::string verify = std::string(std::getenv("PACKTREE_BINARY_DIR")) +
                             "/tools/packtree replay verify " + a + " > " + a + ".verify 2>&1";
  EXPECT_EQ(std::system(verify.c_str()), 0);
  std::ifstream in(a + ".verify");
  std::stringstream verified;
  verified << in.rdbuf();
  EXPECT_NE(verified.str().find("2 replay files: all OK"), std::string::npos) << verified.str();
  // Two ranks play other episodes than one process (each rank its own seed): not the same run.
  ASSERT_EQ(Train(0, single).exit_code, 0);
  EXPECT_NE(LoadCheckpoint(a + "/checkpoint_last.h5")->params,
            LoadCheckpoint(single + "/checkpoint_last.h5")->params);
}

TEST(MpiTrain, DiffusionProposerTwoRanksRerunBitIdentical) {
  // The denoiser's gradient goes through the same sums; diffusion_join 0 lets the proposals join
  // after the warm start, so the gate (global proposal counts) is on the path too.
  const std::string a = Dir("mpi_diffusion_a"), b = Dir("mpi_diffusion_b");
  const std::string proposer = "--set diffusion_samples=4 --set diffusion_join=0";
  const RunResult ra = Train(2, a, proposer);
  ASSERT_EQ(ra.exit_code, 0) << ra.output;
  ASSERT_EQ(Train(2, b, proposer).exit_code, 0);
  ExpectSameTraining(a, b);
  std::ifstream log(a + "/train_log.csv");
  std::string line, last;
  while (std::getline(log, line)) last = line;
  EXPECT_EQ(last.substr(last.size() - 2), ",1") << last;  // proposals_joined
}

TEST(MpiTrain, TwoRanksResumeBitIdentical) {
  const std::string whole = Dir("mpi_resume_whole"), part = Dir("mpi_resume_part");
  ASSERT_EQ(Train(2, whole).exit_code, 0);
  ASSERT_EQ(Train(2, part, "--steps 256").exit_code, 0);  // 4 of the 6 updates
  const RunResult r = Train(2, part, "--resume " + part + "/checkpoint_last.h5");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ExpectSameTraining(whole, part);
  // The checkpoint holds both ranks' rollout state: one rank cannot take it over.
  const RunResult one = Train(1, Dir("mpi_resume_one"), "--resume " + part + "/checkpoint_last.h5");
  EXPECT_NE(one.exit_code, 0);
  EXPECT_NE(one.output.find("written by a run of 2 rank(s), this run has 1"), std::string::npos)
      << one.output;
}

TEST(MpiTrain, ValidationSplitOverRanksMatchesTheSingleProcess) {
  // A learning rate of 0 from the first update on (the decay to a final fraction 0 ends at step
  // 1): both runs keep the initial parameters, so the validations see one network; 2 ranks
  // validate 5 and 4 of the 9 sequences and gather them.
  const std::string single = Dir("mpi_val_single"), two = Dir("mpi_val_two");
  const std::string frozen =
      "--set lr_decay_begin=0 --set lr_decay_end=1 --set lr_final_fraction=0 --set "
      "val_sequences=9";
  ASSERT_EQ(Train(0, single, frozen).exit_code, 0);
  const RunResult r = Train(2, two, frozen);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string v1 = ValidationColumn(single), v2 = ValidationColumn(two);
  EXPECT_NE(v1.find("0."), std::string::npos) << v1;  // validations ran
  EXPECT_EQ(v1, v2);
}

TEST(MpiTrain, ChecksumStopsRanksThatDrift) {
  const RunResult r = Train(2, Dir("mpi_corrupt"), "", "PACKTREE_FAULT=corrupt:1:3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("after update 4: rank(s) 1 hold parameters that differ"),
            std::string::npos)
      << r.output;
}

TEST(MpiTrain, KilledRankEndsTheJobAndTheCheckpointResumes) {
  const std::string whole = Dir("mpi_kill_whole"), killed = Dir("mpi_kill");
  const RunResult r = Train(2, killed, "", "PACKTREE_FAULT=kill:1:3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("rank 1"), std::string::npos) << r.output;
  auto c = LoadCheckpoint(killed + "/checkpoint_last.h5");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->updates, 2);  // the last checkpoint before the fault (checkpoint_every 2)
  const RunResult resumed = Train(2, killed, "--resume " + killed + "/checkpoint_last.h5");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  ASSERT_EQ(Train(2, whole).exit_code, 0);
  ExpectSameTraining(whole, killed);
}

TEST(MpiTrain, HungRankEndsTheJobNamingIt) {
  const std::string hung = Dir("mpi_hang");
  const RunResult r = Train(2, hung, "--set mpi_timeout_s=2", "PACKTREE_FAULT=hang:1:3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("rank(s) 1 never reached it"), std::string::npos) << r.output;
  auto c = LoadCheckpoint(hung + "/checkpoint_last.h5");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->updates, 2);
}

}  // namespace
}  // namespace packtree::train
