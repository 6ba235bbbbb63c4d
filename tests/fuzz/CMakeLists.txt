# Fuzz targets for every reader of outside data (docs/reliability.md). Each <name>_fuzz.cc defines
# LLVMFuzzerTestOneInput. Two ways to build them:
#   - PACKTREE_BUILD_FUZZERS=ON (clang): libFuzzer executables fuzz_<name> with ASan + UBSan (the
#     whole tree is compiled with -fsanitize=fuzzer-no-link,address,undefined); build them with
#     `cmake --build <dir> --target packtree_fuzzers` and run e.g.
#     `<dir>/tests/fuzz/fuzz_sequence_csv -max_total_time=60 <corpus copy> tests/fuzz/corpus/sequence_csv`.
#   - ordinary test builds (any compiler): fuzz_replay_<name>, the same target with replay_main.cc,
#     run by ctest (label `fuzz`) over the committed seed corpus corpus/<name>/ and the crash
#     reproducers regressions/<name>/, so every input that once failed stays a regression test.
set(PACKTREE_FUZZ_TARGETS sequence_csv placements_csv setting_overrides)
set(PACKTREE_FUZZ_DEPS_sequence_csv packtree::core)
set(PACKTREE_FUZZ_DEPS_placements_csv packtree::core)
set(PACKTREE_FUZZ_DEPS_setting_overrides packtree::core packtree_fuzz_checker)
# Targets whose reader has not landed yet are skipped (see docs/reliability.md).
if(EXISTS ${PROJECT_SOURCE_DIR}/train/config.h AND TARGET packtree_train)
  list(APPEND PACKTREE_FUZZ_TARGETS train_config)
  set(PACKTREE_FUZZ_DEPS_train_config packtree::train)
endif()
if(EXISTS ${PROJECT_SOURCE_DIR}/train/replay_io.h AND TARGET packtree_train)
  list(APPEND PACKTREE_FUZZ_TARGETS replay_io)
  set(PACKTREE_FUZZ_DEPS_replay_io packtree::train)
endif()
if(EXISTS ${PROJECT_SOURCE_DIR}/model/checkpoint.cc AND TARGET packtree_model)
  list(APPEND PACKTREE_FUZZ_TARGETS checkpoint)
  set(PACKTREE_FUZZ_DEPS_checkpoint packtree::model)
endif()

# The independent checker (tests/core/checker.h) is an oracle of the setting target.
if(TARGET packtree_test_checker)
  add_library(packtree_fuzz_checker ALIAS packtree_test_checker)
else()
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  add_library(packtree_fuzz_checker STATIC ${PROJECT_SOURCE_DIR}/tests/core/checker.cc)
  target_link_libraries(packtree_fuzz_checker PUBLIC packtree::core PRIVATE Eigen3::Eigen)
  target_include_directories(packtree_fuzz_checker PUBLIC ${PROJECT_SOURCE_DIR})
endif()

set(PACKTREE_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})
if(PACKTREE_BUILD_FUZZERS)
  add_custom_target(packtree_fuzzers)
endif()
foreach(name ${PACKTREE_FUZZ_TARGETS})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/${name}_fuzz.cc)
  if(NOT EXISTS ${src})
    continue()
  endif()
  set(inputs ${PACKTREE_FUZZ_DIR}/corpus/${name})
  if(EXISTS ${PACKTREE_FUZZ_DIR}/regressions/${name})
    list(APPEND inputs ${PACKTREE_FUZZ_DIR}/regressions/${name})
  endif()
  if(PACKTREE_BUILD_FUZZERS)
    set(exe fuzz_${name})
    add_executable(${exe} ${src})
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    add_dependencies(packtree_fuzzers ${exe})
    set(cmd ${exe} -runs=0 ${inputs})
  else()
    set(exe fuzz_replay_${name})
    add_executable(${exe} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cc)
    set(cmd ${exe} ${inputs})
  endif()
  target_link_libraries(${exe} PRIVATE ${PACKTREE_FUZZ_DEPS_${name}})
  target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
  add_test(NAME ${exe} COMMAND ${cmd})
  set_tests_properties(${exe} PROPERTIES LABELS fuzz
    ENVIRONMENT "PACKTREE_SOURCE_DIR=${PROJECT_SOURCE_DIR};PACKTREE_BINARY_DIR=${PROJECT_BINARY_DIR}")
endforeach()

# The generator of the HDF5 seed inputs (not built by default; see make_hdf5_seeds.cc).
if(NOT PACKTREE_BUILD_FUZZERS AND TARGET packtree_train_test_fixture)
  add_executable(fuzz_make_hdf5_seeds EXCLUDE_FROM_ALL make_hdf5_seeds.cc)
  target_link_libraries(fuzz_make_hdf5_seeds PRIVATE packtree_train_test_fixture packtree::train)
endif()
