# Tests of the command-line tools' libraries (pictures of packings; needs OpenCV).
if(PACKTREE_WITH_OPENCV)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  packtree_add_test(tools_render_test
    SOURCES render_test.cc ${PROJECT_SOURCE_DIR}/tools/render.cc
    DEPS packtree::core opencv_core opencv_imgproc opencv_imgcodecs
    LABELS tools)
endif()
# tools/seeds_table.py and tools/make_results.sh's rendering of the training-seed spread.
add_test(NAME tools_seeds_table COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/seeds_table_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(tools_seeds_table PROPERTIES LABELS tools)
