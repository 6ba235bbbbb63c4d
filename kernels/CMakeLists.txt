# Network kernels: flat parameters, linear/MLP, SW-GAN attention, the reference encoder,
# pointer and value heads, losses, Adam, and the DDPM denoiser. No threads inside.
# Eigen (header-only) serves the large products of internal/matmul.cc; no public header
# includes it, so it is a private dependency.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
packtree_add_library(kernels
  SOURCES
    kernel_path.cc
    parameter_store.cc
    internal/matmul.cc
    internal/tile_dispatch.cc
    linear.cc
    segments.cc
    sw_gan.cc
    heads.cc
    losses.cc
    optimizer.cc
    diffusion.cc
    attention.cc
    policy.cc
  DEPS packtree::core)
target_link_libraries(packtree_kernels PRIVATE Eigen3::Eigen)
# Lets GCC if-convert float min/max and ?: (exp, LeakyReLU) and inline sqrt without errno so
# those loops vectorize; no value changes (we never read FP exception flags or errno).
target_compile_options(packtree_kernels PRIVATE -fno-trapping-math -fno-math-errno)

# The kernel ISA chosen at run time (docs/kernels.md, "Kernel ISA chosen at run time"): the
# hot units (tile_gemm.cc, vector_rows.cc) are compiled once per ISA, each copy in its own
# namespace (PACKTREE_ISA_NS),
# and kernel_path.cc picks one by cpuid or PACKTREE_ISA. A -march=native build has one copy.
set(PACKTREE_KERNEL_ISA_FLAGS_baseline "")
set(PACKTREE_KERNEL_ISA_FLAGS_avx2 -mavx2 -mfma)
set(PACKTREE_KERNEL_ISA_FLAGS_avx512 -mavx2 -mfma -mavx512f -mavx512bw -mavx512dq -mavx512vl)
if(PACKTREE_NATIVE)
  set(PACKTREE_KERNEL_ISAS native)
  target_compile_definitions(packtree_kernels PRIVATE PACKTREE_KERNELS_NATIVE)
elseif(NOT CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(PACKTREE_KERNEL_ISAS baseline)  # the AVX copies exist for x86-64 only
  target_compile_definitions(packtree_kernels PRIVATE PACKTREE_KERNELS_BASELINE_ONLY)
else()
  set(PACKTREE_KERNEL_ISAS baseline avx2 avx512)
endif()
set(PACKTREE_KERNEL_ISAS ${PACKTREE_KERNEL_ISAS} PARENT_SCOPE)
# The attention rows give the baseline's bits on every ISA (no FMA contraction there), the same
# as the Score() that SwGanLayer::Backward recomputes in sw_gan.cc (compiled without ISA flags).
if(NOT PACKTREE_NATIVE)
  set_source_files_properties(internal/vector_rows.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
endif()
foreach(isa IN LISTS PACKTREE_KERNEL_ISAS)
  add_library(packtree_kernels_${isa} OBJECT internal/tile_gemm.cc internal/vector_rows.cc)
  target_include_directories(packtree_kernels_${isa} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(packtree_kernels_${isa} PRIVATE PACKTREE_ISA_NS=isa_${isa})
  target_compile_options(packtree_kernels_${isa} PRIVATE ${PACKTREE_KERNEL_ISA_FLAGS_${isa}}
                         -fno-trapping-math -fno-math-errno)
  target_sources(packtree_kernels PRIVATE $<TARGET_OBJECTS:packtree_kernels_${isa}>)
endforeach()
