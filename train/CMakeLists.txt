find_package(TBB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
packtree_add_library(train
  SOURCES
    config.cc
    plot.cc
    replay_buffer.cc
    replay_writer.cc
    replay_reader.cc
    replay_verify.cc
    trainer.cc
    trainer_rollout.cc
    trainer_diffusion.cc
    trainer_update.cc
    trainer_state.cc
  DEPS packtree::rollout packtree::model packtree::kernels packtree::core TBB::tbb
       nlohmann_json::nlohmann_json)
target_link_libraries(packtree_train PRIVATE packtree_hdf5)

# OpenCV only draws the curve PNG (plot.cc); without it the PNG is skipped (docs/training.md).
if(PACKTREE_WITH_OPENCV)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  target_link_libraries(packtree_train PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
  set_source_files_properties(plot.cc PROPERTIES COMPILE_DEFINITIONS PACKTREE_HAVE_OPENCV=1)
endif()
