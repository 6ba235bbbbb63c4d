# The physics verifier (docs/physics.md): the only part that depends on Bullet (Debian's
# libbullet-dev, found through pkg-config; the double-precision build, bullet-float64).
# PACKTREE_BUILD_PHYSICS=AUTO builds it when Bullet is found, ON requires Bullet, OFF skips it.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  if(PACKTREE_BUILD_PHYSICS STREQUAL "ON")
    pkg_check_modules(PACKTREE_BULLET REQUIRED IMPORTED_TARGET bullet-float64)
  else()
    pkg_check_modules(PACKTREE_BULLET QUIET IMPORTED_TARGET bullet-float64)
  endif()
elseif(PACKTREE_BUILD_PHYSICS STREQUAL "ON")
  message(FATAL_ERROR "PACKTREE_BUILD_PHYSICS=ON: pkg-config is needed to find Bullet")
endif()
if(NOT PACKTREE_BULLET_FOUND)
  message(STATUS "physics: Bullet (libbullet-dev) not found; `packtree physics` is not built")
  return()
endif()
packtree_add_library(physics SOURCES verifier.cc DEPS packtree::core)
# Private: no public header includes Bullet, and BT_USE_DOUBLE_PRECISION stays in verifier.cc.
target_link_libraries(packtree_physics PRIVATE PkgConfig::PACKTREE_BULLET)
# Bullet's headers are not -Wall -Wextra clean; they are system headers here.
get_target_property(_bullet_inc PkgConfig::PACKTREE_BULLET INTERFACE_INCLUDE_DIRECTORIES)
if(_bullet_inc)
  target_include_directories(packtree_physics SYSTEM PRIVATE ${_bullet_inc})
endif()
