# The packtree Python module (docs/python.md): packtree/_packtree (pybind11) + the pure-Python
# packtree/__init__.py, laid out in ${CMAKE_CURRENT_BINARY_DIR} so that
# PYTHONPATH=<build>/python imports it from the build tree, and installed by `cmake --install`.
# It targets Debian's interpreter (/usr/bin/python3, Python 3.11); packtree/__init__.py refuses
# any other with a message naming both.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The interpreter the module is built for")
if(PACKTREE_BUILD_PYTHON STREQUAL "ON")
  set(packtree_python_required REQUIRED)
endif()
find_package(Python3 3.11 EXACT COMPONENTS Interpreter Development.Module
             ${packtree_python_required})
if(Python3_FOUND)
  find_package(pybind11 CONFIG ${packtree_python_required})
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "packtree Python module: not built (needs Python 3.11 at ${Python3_EXECUTABLE} "
                 "with its headers and pybind11: Debian's python3-dev and pybind11-dev)")
  return()
endif()
find_package(TBB REQUIRED)

set(package_dir ${CMAKE_CURRENT_BINARY_DIR}/packtree)
pybind11_add_module(packtree_python MODULE NO_EXTRAS module.cc module_env.cc module_io.cc)
set_target_properties(packtree_python PROPERTIES OUTPUT_NAME _packtree
                                                 LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_link_libraries(packtree_python PRIVATE packtree::rollout packtree::train packtree::model
                                              packtree::core TBB::tbb)
target_include_directories(packtree_python PRIVATE ${PROJECT_SOURCE_DIR})
set(PACKTREE_PYTHON_INSTALL_DIR
    lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages
    CACHE STRING "Install folder of the packtree package, relative to CMAKE_INSTALL_PREFIX")
# Where the interpreter check of __init__.py comes from: the build's interpreter.
set(PACKTREE_PYTHON_PREFIX ${Python3_STDLIB})
configure_file(packtree/_build_info.py.in ${package_dir}/_build_info.py @ONLY)
configure_file(packtree/__init__.py ${package_dir}/__init__.py COPYONLY)

install(TARGETS packtree_python LIBRARY DESTINATION ${PACKTREE_PYTHON_INSTALL_DIR}/packtree)
install(FILES ${package_dir}/__init__.py ${package_dir}/_build_info.py
        DESTINATION ${PACKTREE_PYTHON_INSTALL_DIR}/packtree)

if(PACKTREE_BUILD_TESTS)
  # The C++ side of the alignment test: EnvBatch's observations written to files
  # (tests/python/test_env_batch.py compares them with the module's).
  add_executable(python_obs_dump ${PROJECT_SOURCE_DIR}/tests/python/obs_dump.cc)
  target_link_libraries(python_obs_dump PRIVATE packtree::rollout packtree::core)
  add_test(NAME python_pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python_pytest PROPERTIES
    LABELS python
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};PACKTREE_SOURCE_DIR=${PROJECT_SOURCE_DIR};PACKTREE_BINARY_DIR=${PROJECT_BINARY_DIR};PACKTREE_OBS_DUMP=$<TARGET_FILE:python_obs_dump>")
endif()
