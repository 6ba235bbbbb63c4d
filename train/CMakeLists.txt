packtree_add_library(train
  SOURCES
    config.cc
    network.cc
    plot.cc
    replay_buffer.cc
    replay_io.cc
    checkpoint.cc
    trainer.cc
  DEPS packtree::rollout packtree::kernels packtree::core TBB::tbb nlohmann_json::nlohmann_json
       opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(packtree_train PRIVATE ${HDF5_INCLUDE_DIRS})
# zlib's crc32 for the checkpoint checksums (zlib is already linked through HDF5).
find_package(ZLIB REQUIRED)
target_link_libraries(packtree_train PRIVATE ${HDF5_C_LIBRARIES} ZLIB::ZLIB)
