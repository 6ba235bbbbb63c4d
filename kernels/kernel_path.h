// Switch between the fast kernels and the scalar reference kernels, and choose the instruction
// set (ISA) the fast kernels run with.
//
// Every kernel with a fast implementation (blocked loops, Eigen products) keeps a plain-loop
// reference twin that is the test oracle. The switch is process-wide; tests flip it with
// ScopedKernelPath. Kernels read it once per call, so flipping it between calls is safe, but
// flipping it while another thread is inside a kernel gives that call either path.
//
// The fast kernels' hot units are compiled once per ISA (docs/kernels.md, "Kernel ISA chosen at
// run time"): the first use picks the widest one the CPU supports, or the one named by the
// environment variable PACKTREE_ISA (baseline, avx2, avx512). A -DPACKTREE_NATIVE=ON build has
// one ISA only, kNative. Paths may differ in the last bits (FMA contraction), so every rank
// and machine of a job must run the same ISA to get identical parameters: log IsaName().
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace packtree::kernels {

enum class KernelPath { kFast = 0, kReference = 1 };

void SetKernelPath(KernelPath path);
KernelPath GetKernelPath();
inline bool UseReference() { return GetKernelPath() == KernelPath::kReference; }

// Sets the path for the lifetime of the object and restores the previous one afterwards.
class ScopedKernelPath {
 public:
  explicit ScopedKernelPath(KernelPath path) : previous_(GetKernelPath()) { SetKernelPath(path); }
  ~ScopedKernelPath() { SetKernelPath(previous_); }
  ScopedKernelPath(const ScopedKernelPath&) = delete;
  ScopedKernelPath& operator=(const ScopedKernelPath&) = delete;

 private:
  KernelPath previous_;
};

// kBaseline: the portable build's SSE2 code. kAvx2: AVX2 + FMA. kAvx512: AVX-512 F/BW/DQ/VL +
// FMA. kNative: a -DPACKTREE_NATIVE=ON build (everything compiled with -march=native).
enum class Isa { kBaseline = 0, kAvx2 = 1, kAvx512 = 2, kNative = 3 };

// "baseline", "avx2", "avx512" or "native".
const char* IsaName(Isa isa);
// Parses a PACKTREE_ISA value; the error names the variable and the accepted values.
StatusOr<Isa> ParseIsa(const std::string& name);
// The ISAs this build has and this CPU can run, narrowest first (the last one is the default).
std::vector<Isa> SupportedIsas();
// The ISA in use. The first call resolves it: PACKTREE_ISA if set (a value this build or CPU
// cannot run prints a message naming the variable and exits with status 2, before any kernel
// runs; kernel_path.cc resolves it during static initialisation), else (unset or empty) the
// widest supported.
Isa GetIsa();
inline const char* IsaName() { return IsaName(GetIsa()); }
// Switches the ISA (tests, benchmarks); an ISA the build or CPU lacks is an error and changes
// nothing. Same thread-safety as SetKernelPath.
Status SetIsa(Isa isa);
// Whether the ISA in use may contract a*b+c into FMA (fast vs reference then differ in the last
// bits; without it they agree bit for bit where the accumulation order is the same).
inline bool IsaMayContract() { return GetIsa() != Isa::kBaseline; }

}  // namespace packtree::kernels
