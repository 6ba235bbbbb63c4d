# The deploy runtime (docs/deploy_runtime.md): the bundle and the C++ runtime (gtest), the C API
# from a program compiled as C against libpacktree_deploy.so, the library's exports and links.
if(NOT TARGET packtree_deploy_runtime)
  return()
endif()

# Bundle format, refusals, bit-identity with eval's path (with and without a proposer), the
# runtime's error paths.
packtree_add_test(deploy_runtime_test SOURCES runtime_test.cc
  DEPS packtree::deploy_runtime packtree_model_test_fixture packtree_hdf5 LABELS deploy)

# The C test's fixture: the pct-s1 bundle and eval's decisions for 8 episodes of --seed 7.
add_executable(deploy_make_bundle make_bundle.cc)
target_link_libraries(deploy_make_bundle PRIVATE packtree::deploy_runtime)
set(bundle_dir ${CMAKE_CURRENT_BINARY_DIR}/c_api_test)
file(MAKE_DIRECTORY ${bundle_dir})
add_test(NAME deploy_c_api_make_bundle
  COMMAND deploy_make_bundle ${PROJECT_SOURCE_DIR}/models/pct-s1.h5 pct-s1
          ${bundle_dir}/pct-s1.bundle.h5 ${bundle_dir}/expected.txt 8)
set_tests_properties(deploy_c_api_make_bundle PROPERTIES FIXTURES_SETUP deploy_c_bundle
  LABELS deploy)

add_executable(deploy_c_api_test c_api_test.c)
set_target_properties(deploy_c_api_test PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
  C_EXTENSIONS OFF)
target_compile_options(deploy_c_api_test PRIVATE -pedantic-errors)
target_link_libraries(deploy_c_api_test PRIVATE packtree_deploy_c m)
add_test(NAME deploy_c_api_test
  COMMAND deploy_c_api_test ${bundle_dir}/pct-s1.bundle.h5 ${bundle_dir}/expected.txt ${bundle_dir})
set_tests_properties(deploy_c_api_test PROPERTIES FIXTURES_REQUIRED deploy_c_bundle LABELS deploy)

# The header is C89 too (built, never run).
add_library(deploy_c89_header_check OBJECT c89_header_check.c)
set_target_properties(deploy_c89_header_check PROPERTIES C_STANDARD 90 C_STANDARD_REQUIRED ON
  C_EXTENSIONS OFF)
target_compile_options(deploy_c89_header_check PRIVATE -pedantic-errors)
target_include_directories(deploy_c89_header_check PRIVATE ${PROJECT_SOURCE_DIR})

# libpacktree_deploy.so exports the C API only and needs no oneTBB or OpenCV.
add_test(NAME deploy_c_library_exports_only_the_api
  COMMAND ${CMAKE_COMMAND} -DLIBRARY=$<TARGET_FILE:packtree_deploy_c>
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake)
add_test(NAME deploy_c_library_links_no_tbb
  COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:packtree_deploy_c>
          -P ${PROJECT_SOURCE_DIR}/tests/model/check_no_tbb.cmake)
set_tests_properties(deploy_c_library_exports_only_the_api deploy_c_library_links_no_tbb
  PROPERTIES LABELS deploy)

# `packtree export` and `packtree bundle` end to end (with the command line only).
if(TARGET packtree)
  add_test(NAME deploy_runtime_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh
           $<TARGET_FILE:packtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(deploy_runtime_cli PROPERTIES LABELS "deploy;cli")
endif()
