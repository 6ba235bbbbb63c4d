# The model layer: the network's input features, the typed model spec, the policy (network +
# denoiser in one parameter layout), NetworkPolicy and the checkpoint file. Over core and kernels
# only: no oneTBB, no OpenCV (the robot runtime and the Python module link it without the
# trainer). HDF5 (C) and zlib for the checkpoint file, nlohmann-json (header-only) for its config.
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

# The HDF5 C library as a normal target, for model/, train/ and the tests that read files
# directly (FindHDF5 only sets variables in this directory).
add_library(packtree_hdf5 INTERFACE)
target_include_directories(packtree_hdf5 SYSTEM INTERFACE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(packtree_hdf5 INTERFACE ${HDF5_C_LIBRARIES})

packtree_add_library(model
  SOURCES
    observation.cc
    model_spec.cc
    policy_model.cc
    network_policy.cc
    checkpoint.cc
    internal/hdf5_util.cc
  DEPS packtree::kernels packtree::core)
# nlohmann-json is header-only and used by .cc files only (model/internal/config_json.h), but
# train/config.cc includes that header too, so it is public.
target_link_libraries(packtree_model PUBLIC nlohmann_json::nlohmann_json)
# model/internal/hdf5_util.h includes <hdf5.h> and the replay files (train/internal/replay_schema.h) include it: HDF5's headers
# are public to the packtree libraries; zlib's crc32 serves the checkpoint checksums.
target_link_libraries(packtree_model PUBLIC packtree_hdf5 PRIVATE ZLIB::ZLIB)

# The promise of this layer, checked when CMake configures: nothing packtree_model links, directly
# or through its dependencies, is oneTBB or OpenCV (tests/model also checks the built program).
function(packtree_check_no_forbidden_links target)
  set(seen "")
  set(todo ${target})
  while(todo)
    list(POP_FRONT todo t)
    if(t IN_LIST seen)
      continue()
    endif()
    list(APPEND seen ${t})
    if(t MATCHES "^(TBB::|tbb|opencv_|.*libtbb|.*libopencv)")
      message(FATAL_ERROR "packtree::model must not link oneTBB or OpenCV, but links ${t}")
    endif()
    if(TARGET ${t})
      get_target_property(aliased ${t} ALIASED_TARGET)
      if(aliased)
        list(APPEND todo ${aliased})
      endif()
      get_target_property(type ${t} TYPE)
      get_target_property(libs ${t} INTERFACE_LINK_LIBRARIES)
      if(libs)
        list(APPEND todo ${libs})
      endif()
      if(NOT type STREQUAL "INTERFACE_LIBRARY")
        get_target_property(libs ${t} LINK_LIBRARIES)
        if(libs)
          list(APPEND todo ${libs})
        endif()
      endif()
    endif()
  endwhile()
endfunction()
packtree_check_no_forbidden_links(packtree_model)
