# deploy/vision: box measurement from depth images, the synthetic depth camera and the hand-eye
# calibration (docs/deploy_vision.md). Needs OpenCV (core, imgproc, calib3d, imgcodecs) and
# nlohmann-json (header-only, the calibration files); no oneTBB, no HDF5.
find_package(OpenCV QUIET COMPONENTS core imgproc calib3d imgcodecs)
find_package(nlohmann_json 3 QUIET)
if(NOT OpenCV_FOUND OR NOT nlohmann_json_FOUND)
  message(STATUS "deploy/vision: OpenCV (core imgproc calib3d imgcodecs) or nlohmann-json not "
                 "found; packtree::deploy_vision and `packtree measure-accuracy` are not built")
  return()
endif()
packtree_add_library(deploy_vision SOURCES camera.cc synthetic.cc measure.cc handeye.cc accuracy.cc
                     DEPS packtree::core)
# OpenCV and the JSON library stay out of the public headers.
target_link_libraries(packtree_deploy_vision PRIVATE opencv_core opencv_imgproc opencv_calib3d
                                                     opencv_imgcodecs nlohmann_json::nlohmann_json)
