# Test support shared with tests/train: temporary files, schema version 1 checkpoints.
add_library(packtree_model_test_fixture STATIC files.cc checkpoint_v1.cc)
target_link_libraries(packtree_model_test_fixture PUBLIC packtree::model PRIVATE packtree_hdf5)
target_include_directories(packtree_model_test_fixture PUBLIC ${PROJECT_SOURCE_DIR})

# Checkpoints: round trip, one clear line per bad file, schema version 1 migration.
packtree_add_test(model_checkpoint_test SOURCES checkpoint_test.cc
  DEPS packtree_model_test_fixture packtree::model packtree_hdf5 LABELS model)
# The model spec (keys, validation, sizes), the policy model (layouts, the denoiser), the network
# policy (checkpoint notes, the greedy choice).
foreach(name model_spec_test policy_model_test network_policy_test)
  packtree_add_test(model_${name} SOURCES ${name}.cc DEPS packtree_model_test_fixture packtree::model
    LABELS model)
endforeach()

# A program that links only the model layer (core, kernels, model: no rollout, train or oneTBB)
# and plays a committed model online, item by item. The test checks its utilization against
# `packtree eval` (the expected values and how they were measured: online_episode.cc).
add_executable(model_online_episode online_episode.cc)
target_link_libraries(model_online_episode PRIVATE packtree::model)
add_test(NAME model_online_episode
  COMMAND model_online_episode ${PROJECT_SOURCE_DIR}/models --check)
set_tests_properties(model_online_episode PROPERTIES LABELS model)
# The built program needs no oneTBB or OpenCV shared library (the configure-time check in
# model/CMakeLists.txt covers the target's declared links; this covers what the linker kept).
add_test(NAME model_online_episode_links_no_tbb
  COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:model_online_episode>
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_tbb.cmake)
set_tests_properties(model_online_episode_links_no_tbb PROPERTIES LABELS model)
