# The robot cell end to end (label deploy): the synthetic camera, the fake controller, the bundle.
if(TARGET packtree_deploy_cell)
  packtree_add_test(deploy_cell_test SOURCES cell_test.cc
    DEPS packtree::deploy_cell packtree::model LABELS deploy)
endif()
if(TARGET packtree_deploy_cell AND TARGET packtree)
  add_test(NAME deploy_cell_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cell_cli_test.sh
           $<TARGET_FILE:packtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(deploy_cell_cli PROPERTIES LABELS "cli;deploy")
endif()
