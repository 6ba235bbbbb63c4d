find_package(TBB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
packtree_add_library(train
  SOURCES
    config.cc
    distributed.cc
    distributed_trainer.cc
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

# The MPI transport (train/distributed_mpi.cc) when the top-level CMakeLists.txt found MPI
# (PACKTREE_MPI); without it, distributed.cc's single process is the only communicator.
if(MPI_C_FOUND)
  target_sources(packtree_train PRIVATE distributed_mpi.cc)
  target_link_libraries(packtree_train PRIVATE MPI::MPI_C)
  set_source_files_properties(distributed.cc PROPERTIES COMPILE_DEFINITIONS PACKTREE_HAVE_MPI=1)
endif()
