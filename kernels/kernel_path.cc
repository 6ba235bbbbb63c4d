#include "kernels/kernel_path.h"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>

namespace packtree::kernels {
namespace {

std::atomic<KernelPath> g_path{KernelPath::kFast};

// -1 until resolved (constant-initialised, so a kernel called during another unit's static
// initialisation resolves it first).
std::atomic<int> g_isa{-1};

bool CpuHas(Isa isa) {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();  // needed when this runs before the CPU model's own constructor
#endif
  switch (isa) {
    case Isa::kBaseline:
      return true;
#if defined(__x86_64__) || defined(__i386__)
    case Isa::kAvx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::kAvx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
             __builtin_cpu_supports("fma");
#else
    case Isa::kAvx2:
    case Isa::kAvx512:
      return false;
#endif
    case Isa::kNative:
      return true;  // a -march=native build assumes the CPU it was built on
  }
  return false;
}

// The ISAs this build was compiled with (kernels/CMakeLists.txt defines PACKTREE_KERNELS_NATIVE
// for a -DPACKTREE_NATIVE=ON build, PACKTREE_KERNELS_BASELINE_ONLY off x86-64).
std::vector<Isa> BuiltIsas() {
#if defined(PACKTREE_KERNELS_NATIVE)
  return {Isa::kNative};
#elif defined(PACKTREE_KERNELS_BASELINE_ONLY)
  return {Isa::kBaseline};
#else
  return {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512};
#endif
}

std::string Names(const std::vector<Isa>& isas) {
  std::string s;
  for (Isa isa : isas) s += std::string(s.empty() ? "" : ", ") + IsaName(isa);
  return s;
}

Status CheckRunnable(Isa isa) {
  bool built = false;
  for (Isa b : BuiltIsas()) built = built || b == isa;
  if (!built) {
    return InvalidArgument(std::string("kernel ISA ") + IsaName(isa) +
                           " is not in this build (it has: " + Names(BuiltIsas()) + ")");
  }
  if (!CpuHas(isa)) {
    return FailedPrecondition(std::string("kernel ISA ") + IsaName(isa) +
                              " is not supported by this CPU (it runs: " + Names(SupportedIsas()) +
                              ")");
  }
  return Status();
}

Isa Resolve() {
  const char* env = std::getenv("PACKTREE_ISA");
  if (env == nullptr || *env == '\0') return SupportedIsas().back();
  StatusOr<Isa> isa = ParseIsa(env);
  Status st = isa.ok() ? CheckRunnable(*isa) : isa.status();
  if (!st.ok()) {
    std::fprintf(stderr, "error: PACKTREE_ISA=%s: %s\n", env, st.ToString().c_str());
    std::exit(2);
  }
  return *isa;
}

// Resolves PACKTREE_ISA while the program starts, so a bad value stops it before any work.
const Isa g_isa_at_start = GetIsa();

}  // namespace

void SetKernelPath(KernelPath path) { g_path.store(path, std::memory_order_relaxed); }
KernelPath GetKernelPath() { return g_path.load(std::memory_order_relaxed); }

const char* IsaName(Isa isa) {
  switch (isa) {
    case Isa::kBaseline:
      return "baseline";
    case Isa::kAvx2:
      return "avx2";
    case Isa::kAvx512:
      return "avx512";
    case Isa::kNative:
      return "native";
  }
  return "unknown";
}

StatusOr<Isa> ParseIsa(const std::string& name) {
  for (Isa isa : {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative}) {
    if (name == IsaName(isa)) return isa;
  }
  return InvalidArgument("PACKTREE_ISA: unknown kernel ISA '" + name +
                         "' (expected baseline, avx2, avx512 or native)");
}

std::vector<Isa> SupportedIsas() {
  std::vector<Isa> out;
  for (Isa isa : BuiltIsas()) {
    if (CpuHas(isa)) out.push_back(isa);
  }
  return out;
}

Isa GetIsa() {
  int v = g_isa.load(std::memory_order_relaxed);
  if (v < 0) {
    static std::once_flag once;
    std::call_once(once, [] {
      int expected = -1;
      g_isa.compare_exchange_strong(expected, static_cast<int>(Resolve()));
    });
    v = g_isa.load(std::memory_order_relaxed);
  }
  return static_cast<Isa>(v);
}

Status SetIsa(Isa isa) {
  if (Status st = CheckRunnable(isa); !st.ok()) return st;
  (void)GetIsa();  // resolve first, so a later first call cannot overwrite this choice
  g_isa.store(static_cast<int>(isa), std::memory_order_relaxed);
  return Status();
}

}  // namespace packtree::kernels
