# packtree::deploy_cell: the online packing loop of the robot cell (docs/deploy.md), built when all
# three units it joins were built (vision needs OpenCV, runtime the model layer).
if(NOT (TARGET packtree_deploy_vision AND TARGET packtree_deploy_robot AND
        TARGET packtree_deploy_runtime))
  message(STATUS "deploy/cell: not built (it needs deploy/vision, deploy/robot and deploy/runtime)")
  return()
endif()
find_package(nlohmann_json 3 REQUIRED)
packtree_add_library(deploy_cell
  SOURCES cell.cc
  DEPS packtree::deploy_vision packtree::deploy_robot packtree::deploy_runtime packtree::core)
target_link_libraries(packtree_deploy_cell PRIVATE nlohmann_json::nlohmann_json)
