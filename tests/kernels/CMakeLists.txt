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
packtree_add_test(kernels_isa_test SOURCES isa_test.cc DEPS packtree::kernels LABELS kernels)

# The kernel ISA chosen at run time (docs/kernels.md): every kernels program once more per ISA
# under PACKTREE_ISA. A CPU without the ISA makes the program exit 2 before any test, which
# ctest reports as skipped. The plain runs above take the CPU's default ISA (a native build has
# only that one).
set(kernels_tests kernels_linear_test kernels_sw_gan_test kernels_heads_test kernels_diffusion_test
    kernels_attention_test kernels_fixtures_test kernels_policy_test kernels_library_traps_test
    kernels_isa_test)
list(LENGTH PACKTREE_KERNEL_ISAS num_isas)
foreach(isa IN LISTS PACKTREE_KERNEL_ISAS)
  if(num_isas EQUAL 1)
    break()
  endif()
  foreach(t IN LISTS kernels_tests)
    add_test(NAME ${t}_${isa} COMMAND ${t})
    set_tests_properties(${t}_${isa} PROPERTIES LABELS "kernels;isa" SKIP_RETURN_CODE 2
      ENVIRONMENT "PACKTREE_SOURCE_DIR=${PROJECT_SOURCE_DIR};PACKTREE_BINARY_DIR=${PROJECT_BINARY_DIR};PACKTREE_ISA=${isa}")
  endforeach()
endforeach()
add_test(NAME kernels_isa_env_test COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/isa_env_test.sh
         $<TARGET_FILE:kernels_isa_test>)
set_tests_properties(kernels_isa_env_test PROPERTIES LABELS "kernels;isa")
# The nm check of the per-ISA objects (GNU binutils' nm).
set(isa_objects "")
foreach(isa IN LISTS PACKTREE_KERNEL_ISAS)
  list(APPEND isa_objects $<TARGET_OBJECTS:packtree_kernels_${isa}>)
endforeach()
add_test(NAME kernels_isa_symbols_test COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/isa_symbols_test.sh
         ${CMAKE_NM} ${isa_objects} COMMAND_EXPAND_LISTS)
set_tests_properties(kernels_isa_symbols_test PROPERTIES LABELS "kernels;isa")
