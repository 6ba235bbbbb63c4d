# Tests of deploy/robot (label deploy). Simulated motions last milliseconds, every port is
# ephemeral, so the programs are fast and run in parallel.
if(TARGET packtree_deploy_robot)
  packtree_add_test(deploy_robot_geometry_test
    SOURCES pose_test.cc calibration_test.cc planner_test.cc safety_test.cc urscript_test.cc
    DEPS packtree::deploy_robot LABELS deploy)
  packtree_add_test(deploy_robot_links_test
    SOURCES rtde_test.cc links_test.cc
    DEPS packtree::deploy_robot LABELS deploy threads)
endif()
