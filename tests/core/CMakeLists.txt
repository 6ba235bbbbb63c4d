# Each *_test.cc here is one test program. checker.cc is the independent brute-force checker
# (written separately from core/ on purpose) that the conformance suite trusts.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)  # the checker's least-squares solves
add_library(packtree_test_checker STATIC checker.cc)
target_link_libraries(packtree_test_checker PUBLIC packtree::core PRIVATE Eigen3::Eigen)
target_include_directories(packtree_test_checker PUBLIC ${PROJECT_SOURCE_DIR})

file(GLOB PACKTREE_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(src ${PACKTREE_CORE_TESTS})
  get_filename_component(name ${src} NAME_WE)
  set(labels core)
  if(name MATCHES "stress")
    set(labels stress)
  endif()
  packtree_add_test(core_${name} SOURCES ${src} DEPS packtree::core packtree_test_checker LABELS ${labels})
endforeach()
