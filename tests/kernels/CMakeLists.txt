# Kernels tests: fast vs reference across vector-width tails, finite-difference gradients,
# batch-split invariance, and agreement with PyTorch fixtures in tests/testdata/kernels/.
packtree_add_test(kernels_linear_test SOURCES linear_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_sw_gan_test SOURCES sw_gan_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_heads_test SOURCES heads_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_diffusion_test SOURCES diffusion_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_attention_test SOURCES attention_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_fixtures_test SOURCES fixtures_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_policy_test SOURCES policy_test.cc DEPS packtree::kernels LABELS kernels)
packtree_add_test(kernels_library_traps_test SOURCES library_traps_test.cc DEPS packtree::kernels LABELS kernels)
