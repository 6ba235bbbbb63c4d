cmake_minimum_required(VERSION 3.22)
project(packtree VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PACKTREE_NATIVE "Build with -march=native (not portable; no longer needed for speed: the kernels choose AVX2/AVX-512 at run time)" OFF)
set(PACKTREE_SANITIZE "" CACHE STRING "Sanitizers: empty, address (ASan+UBSan) or thread (TSan)")
option(PACKTREE_BUILD_TESTS "Build the tests" ON)
option(PACKTREE_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(PACKTREE_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz (clang only)" OFF)
option(PACKTREE_WERROR "Treat compiler warnings as errors (tools/test.sh turns it on)" OFF)
# Parts (docs/architecture.md, "Build options"). core/ and kernels/ are always built; each part
# finds its own dependencies, so a core + kernels build needs only Eigen (model/ adds HDF5).
include(CMakeDependentOption)
option(PACKTREE_BUILD_MODEL "Build model/ (the network, NetworkPolicy, checkpoints; needs HDF5)" ON)
cmake_dependent_option(PACKTREE_BUILD_ROLLOUT "Build rollout/ (EnvBatch; needs model, oneTBB)" ON
                       "PACKTREE_BUILD_MODEL" OFF)
cmake_dependent_option(PACKTREE_BUILD_TRAIN "Build train/ (needs rollout, HDF5, nlohmann-json)" ON
                       "PACKTREE_BUILD_ROLLOUT" OFF)
cmake_dependent_option(PACKTREE_BUILD_TOOLS "Build the packtree command line (needs train, CLI11)"
                       ON "PACKTREE_BUILD_TRAIN" OFF)
option(PACKTREE_BUILD_DEPLOY "Build deploy/ (the robot cell: each unit of deploy/CMakeLists.txt)" ON)
# The physics verifier (physics/, docs/physics.md) needs Bullet: AUTO builds it when Bullet is found.
set(PACKTREE_BUILD_PHYSICS AUTO CACHE STRING "Build physics/ (the Bullet verifier): AUTO, ON or OFF")
set_property(CACHE PACKTREE_BUILD_PHYSICS PROPERTY STRINGS AUTO ON OFF)
# The Python module (python/, docs/python.md): AUTO builds it when Debian's Python 3.11 with its
# headers and pybind11 are found, train/ is built and no sanitizer or fuzzer build is asked for.
get_property(python_option_type CACHE PACKTREE_BUILD_PYTHON PROPERTY TYPE)
if(python_option_type STREQUAL "BOOL")  # a build folder from when it was an OFF-only option
  unset(PACKTREE_BUILD_PYTHON CACHE)
endif()
set(PACKTREE_BUILD_PYTHON AUTO CACHE STRING "Build the Python module (python/): AUTO, ON or OFF")
set_property(CACHE PACKTREE_BUILD_PYTHON PROPERTY STRINGS AUTO ON OFF)
# Data-parallel training over MPI (docs/cluster.md): AUTO builds it when find_package(MPI) finds a
# C library (Debian: libopenmpi-dev), ON requires it, OFF builds the single-process trainer only.
set(PACKTREE_MPI AUTO CACHE STRING "Data-parallel training over MPI: AUTO, ON or OFF")
set_property(CACHE PACKTREE_MPI PROPERTY STRINGS AUTO ON OFF)
if(PACKTREE_MPI STREQUAL "ON")
  find_package(MPI REQUIRED COMPONENTS C)
elseif(PACKTREE_MPI STREQUAL "AUTO")
  find_package(MPI COMPONENTS C)
endif()
# OpenCV draws the PNGs: training curves (train/plot.cc) and `packtree render` (tools/render.cc).
# Without it the trainer skips the curve PNG with a message (the CSV log is still written) and
# `packtree render` / `packtree plot` fail with a message.
option(PACKTREE_WITH_OPENCV "Draw PNGs (training curves, packtree render) with OpenCV" ON)

if(PACKTREE_NATIVE)
  add_compile_options(-march=native)
endif()
if(PACKTREE_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(PACKTREE_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(PACKTREE_BUILD_FUZZERS)  # docs/reliability.md: every library gets coverage + ASan/UBSan
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PACKTREE_BUILD_FUZZERS needs clang (CC=clang CXX=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(PACKTREE_WERROR)
  add_compile_options(-Werror)
endif()
# Static libraries that a shared C library or a Python module can link. Our own symbols are
# never interposed, so -fno-semantic-interposition keeps GCC inlining across functions of one
# translation unit as it does without -fPIC (the kernels' speed depends on it).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" OR CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_compile_options(-fno-semantic-interposition)
endif()

# One library target per top-level folder: packtree_add_library(core SOURCES ... DEPS ...)
# creates packtree_core with the alias packtree::core and the repository root on the include path.
function(packtree_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(packtree_${name} ${ARG_SOURCES})
  add_library(packtree::${name} ALIAS packtree_${name})
  target_include_directories(packtree_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(packtree_${name} PUBLIC ${ARG_DEPS})
endfunction()

add_subdirectory(core)
add_subdirectory(kernels)
if(PACKTREE_BUILD_MODEL)
  add_subdirectory(model)
endif()
if(PACKTREE_BUILD_ROLLOUT)
  add_subdirectory(rollout)
endif()
if(PACKTREE_BUILD_TRAIN)
  add_subdirectory(train)
endif()
if(PACKTREE_BUILD_DEPLOY)
  add_subdirectory(deploy)
endif()
if(NOT PACKTREE_BUILD_PHYSICS STREQUAL "OFF")
  add_subdirectory(physics)
endif()
if(PACKTREE_BUILD_TOOLS)
  add_subdirectory(tools)
endif()

if(PACKTREE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  # packtree_add_test(NAME SOURCES a_test.cc ... DEPS packtree::core ... [LABELS l1 l2])
  function(packtree_add_test name)
    cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
    add_executable(${name} ${ARG_SOURCES})
    target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES
      ENVIRONMENT "PACKTREE_SOURCE_DIR=${PROJECT_SOURCE_DIR};PACKTREE_BINARY_DIR=${PROJECT_BINARY_DIR}")
    if(ARG_LABELS)
      set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}")
    endif()
  endfunction()
  add_subdirectory(tests)
endif()
# Fuzz targets: libFuzzer executables (PACKTREE_BUILD_FUZZERS) or corpus replay tests (label fuzz).
if(PACKTREE_BUILD_FUZZERS OR PACKTREE_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()
# After the tests block: python/ registers its pytest run with ctest (label python).
if(PACKTREE_BUILD_PYTHON STREQUAL "ON" AND NOT PACKTREE_BUILD_TRAIN)
  message(FATAL_ERROR "PACKTREE_BUILD_PYTHON=ON needs PACKTREE_BUILD_TRAIN (replay files)")
endif()
if(PACKTREE_BUILD_PYTHON STREQUAL "ON" OR (PACKTREE_BUILD_PYTHON STREQUAL "AUTO" AND
   PACKTREE_BUILD_TRAIN AND PACKTREE_SANITIZE STREQUAL "" AND NOT PACKTREE_BUILD_FUZZERS))
  add_subdirectory(python)
endif()
