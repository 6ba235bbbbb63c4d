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
    internal/tile_gemm.cc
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
