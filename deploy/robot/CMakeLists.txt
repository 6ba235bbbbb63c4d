# packtree::deploy_robot: the UR5 adapter (docs/deploy_robot.md). Poses, calibration files,
# placement -> tool poses, URScript, the safety gate, the UR links (secondary, dashboard, RTDE)
# and the fake controller. POSIX sockets and std::thread only; nlohmann-json for the files.
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
packtree_add_library(deploy_robot
  SOURCES pose.cc calibration.cc planner.cc urscript.cc safety.cc rtde.cc links.cc
          internal/socket.cc fake_controller.cc run.cc
  DEPS packtree::core Threads::Threads)
target_link_libraries(packtree_deploy_robot PRIVATE nlohmann_json::nlohmann_json)
