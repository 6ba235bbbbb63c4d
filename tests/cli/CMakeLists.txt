# End-to-end checks of the packtree command line: exit codes, one-line errors, outputs.
add_test(NAME cli_packtree COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:packtree>
         ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_packtree PROPERTIES LABELS cli)
# `packtree calibrate` and `packtree fake-robot`, built with deploy/robot.
if(TARGET packtree_deploy_robot)
  add_test(NAME cli_packtree_robot COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/robot_cli_test.sh
           $<TARGET_FILE:packtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_packtree_robot PROPERTIES LABELS "cli;deploy")
endif()
