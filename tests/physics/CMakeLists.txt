# The physics verifier's tests (built when physics/ is: Bullet found).
packtree_add_test(physics_verifier_test SOURCES verifier_test.cc
                  DEPS packtree::physics packtree::core LABELS physics)
if(TARGET packtree)
  add_test(NAME cli_physics COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/physics_cli_test.sh
           $<TARGET_FILE:packtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_physics PROPERTIES LABELS "cli;physics")
endif()
