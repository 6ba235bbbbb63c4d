# deploy/vision's tests (built when packtree::deploy_vision is: OpenCV found).
if(NOT TARGET packtree_deploy_vision)
  return()
endif()
packtree_add_test(deploy_vision_camera_test SOURCES camera_test.cc
                  DEPS packtree::deploy_vision LABELS deploy)
packtree_add_test(deploy_vision_measure_test SOURCES measure_test.cc
                  DEPS packtree::deploy_vision LABELS deploy)
packtree_add_test(deploy_vision_handeye_test SOURCES handeye_test.cc
                  DEPS packtree::deploy_vision LABELS deploy)
packtree_add_test(deploy_vision_accuracy_test SOURCES accuracy_test.cc
                  DEPS packtree::deploy_vision LABELS deploy)
if(TARGET packtree)
  add_test(NAME cli_measure_accuracy COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/vision_cli_test.sh
           $<TARGET_FILE:packtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_measure_accuracy PROPERTIES LABELS "cli;deploy")
endif()
