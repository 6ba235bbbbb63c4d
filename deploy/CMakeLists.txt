# deploy/: what runs on the robot PC (docs/deploy.md). Each unit is its own small library and is
# built when its folder exists and its dependencies are found:
#   vision/   packtree::deploy_vision   depth-image box measurement, synthetic depth camera,
#                                       hand-eye calibration (OpenCV)
#   robot/    packtree::deploy_robot    placement -> UR tool pose, calibration files, URScript,
#                                       safety gate, UR links and the fake controller (POSIX)
#   runtime/  packtree::deploy_runtime  export bundle and the decision runtime with the C API
#                                       deploy/packtree_deploy.h (core + kernels + model, libcrypto)
#   cell/     packtree::deploy_cell     the online packing loop joining the three (`packtree cell`)
# packtree::deploy links every unit that was built, for tools/ and the tests.
add_library(packtree_deploy INTERFACE)
add_library(packtree::deploy ALIAS packtree_deploy)
target_include_directories(packtree_deploy INTERFACE ${PROJECT_SOURCE_DIR})
foreach(unit vision robot runtime cell)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${unit}/CMakeLists.txt)
    add_subdirectory(${unit})
    if(TARGET packtree_deploy_${unit})
      target_link_libraries(packtree_deploy INTERFACE packtree::deploy_${unit})
    endif()
  endif()
endforeach()
