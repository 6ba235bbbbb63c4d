find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)
packtree_add_library(train
  SOURCES
    config.cc
    network.cc
    plot.cc
    replay_buffer.cc
    replay_io.cc
    checkpoint.cc
    trainer.cc
    trainer_rollout.cc
    trainer_update.cc
    trainer_state.cc
  DEPS packtree::rollout packtree::kernels packtree::core TBB::tbb nlohmann_json::nlohmann_json)
target_link_libraries(packtree_train PRIVATE packtree_hdf5)
# zlib's crc32 for the checkpoint checksums (zlib is already linked through HDF5).
find_package(ZLIB REQUIRED)
target_link_libraries(packtree_train PRIVATE ZLIB::ZLIB)

# The HDF5 C library as a normal target, for train/ and for the tests that read files directly
# (FindHDF5 only sets variables in this directory).
add_library(packtree_hdf5 INTERFACE)
target_include_directories(packtree_hdf5 SYSTEM INTERFACE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(packtree_hdf5 INTERFACE ${HDF5_C_LIBRARIES})

# OpenCV only draws the curve PNG (plot.cc); without it the PNG is skipped (docs/training.md).
if(PACKTREE_WITH_OPENCV)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  target_link_libraries(packtree_train PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
  set_source_files_properties(plot.cc PROPERTIES COMPILE_DEFINITIONS PACKTREE_HAVE_OPENCV=1)
endif()
