# Tests of deploy/: one folder per unit, built when that unit's library was.
foreach(unit vision robot runtime cell)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${unit}/CMakeLists.txt)
    add_subdirectory(${unit})
  endif()
endforeach()
