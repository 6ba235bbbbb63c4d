find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_executable(packtree packtree_main.cc eval.cc policies.cc bench.cc bench_allreduce.cc train_command.cc
                        render_command.cc replay_command.cc physics_command.cc)
target_link_libraries(packtree PRIVATE packtree::core packtree::rollout packtree::train TBB::tbb CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(packtree PRIVATE ${PROJECT_SOURCE_DIR})
# The packing renderer (render.cc: `packtree render`, `packtree replay render`) needs OpenCV;
# without it those commands fail with a message.
if(PACKTREE_WITH_OPENCV)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  target_sources(packtree PRIVATE render.cc)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_OPENCV=1)
  target_link_libraries(packtree PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
endif()
# `packtree physics` needs the physics verifier (physics/, Bullet); without it the command fails
# with a message.
if(TARGET packtree_physics)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_PHYSICS=1)
  target_link_libraries(packtree PRIVATE packtree::physics)
endif()
# `packtree measure-accuracy` needs deploy/vision (OpenCV); without it the command fails with a
# message.
target_sources(packtree PRIVATE vision_command.cc)
if(TARGET packtree_deploy_vision)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_VISION=1)
  target_link_libraries(packtree PRIVATE packtree::deploy_vision)
endif()
# `packtree fake-robot` and `packtree calibrate` need deploy/robot (tools/robot_command.cc).
if(TARGET packtree_deploy_robot)
  target_sources(packtree PRIVATE robot_command.cc)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_DEPLOY_ROBOT=1)
  target_link_libraries(packtree PRIVATE packtree::deploy_robot)
endif()
# `packtree export` and `packtree bundle` need the deploy runtime (deploy/runtime/).
if(TARGET packtree_deploy_runtime)
  target_sources(packtree PRIVATE export_command.cc)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_DEPLOY_RUNTIME=1)
  target_link_libraries(packtree PRIVATE packtree::deploy_runtime)
endif()
# `packtree cell` needs the robot cell's loop (deploy/cell/: vision, robot and runtime).
if(TARGET packtree_deploy_cell)
  target_sources(packtree PRIVATE cell_command.cc)
  target_compile_definitions(packtree PRIVATE PACKTREE_HAVE_DEPLOY_CELL=1)
  target_link_libraries(packtree PRIVATE packtree::deploy_cell)
endif()
