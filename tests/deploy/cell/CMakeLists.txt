# The robot cell end to end (label deploy): the synthetic camera, the fake controller, the bundle.
if(TARGET packtree_deploy_cell)
  packtree_add_test(deploy_cell_test SOURCES cell_test.cc
    DEPS packtree::deploy_cell packtree::model LABELS deploy)
endif()
