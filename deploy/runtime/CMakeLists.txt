# The export bundle and the on-robot decision runtime (docs/deploy_runtime.md): core + kernels +
# model, OpenSSL's libcrypto for the bundle's SHA-256. No oneTBB, no OpenCV, no training code.
if(NOT PACKTREE_BUILD_MODEL)
  return()
endif()
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

packtree_add_library(deploy_runtime
  SOURCES bundle.cc runtime.cc
  DEPS packtree::model packtree::kernels packtree::core)
target_link_libraries(packtree_deploy_runtime PRIVATE OpenSSL::Crypto packtree_hdf5)
# The promise of this unit, checked when CMake configures (model/CMakeLists.txt's function; the
# tests also check the built shared library's NEEDED entries).
packtree_check_no_forbidden_links(packtree_deploy_runtime)

# libpacktree_deploy.so: the C API of deploy/packtree_deploy.h and nothing else. Its own code is
# compiled with hidden visibility (only PT_EXPORT functions are visible) and the version script
# keeps every symbol of the static libraries it links local.
add_library(packtree_deploy_c SHARED c_api.cc)
set_target_properties(packtree_deploy_c PROPERTIES
  OUTPUT_NAME packtree_deploy
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/exports.map)
target_include_directories(packtree_deploy_c PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(packtree_deploy_c PRIVATE packtree::deploy_runtime)
target_link_options(packtree_deploy_c PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map -Wl,--no-undefined)
