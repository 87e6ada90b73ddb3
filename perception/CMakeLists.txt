# binpick::perception — profiles + poses -> cloud -> patches -> pellet hypotheses, fusion and
# calibration math. Depends on hw; OpenCV privately (images).
add_library(binpick_perception
  src/camera_calibration.cpp
  src/scanner_calibration.cpp
  src/cloud.cpp
  src/detect.cpp
  src/height_map.cpp
  src/pellet_fits.cpp
  src/fusion.cpp
  src/image.cpp
  src/tube_rim.cpp
)
add_library(binpick::perception ALIAS binpick_perception)
target_include_directories(binpick_perception
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# OpenCV's CMake package comes only with the whole of libopencv-dev; the three modules used are
# found directly (Debian's libopencv-{core,imgproc,calib3d}-dev).
find_path(OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
foreach(module core imgproc calib3d)
  find_library(OPENCV_${module}_LIBRARY opencv_${module} REQUIRED)
  list(APPEND OPENCV_LIBRARIES ${OPENCV_${module}_LIBRARY})
endforeach()
target_include_directories(binpick_perception SYSTEM PRIVATE ${OPENCV_INCLUDE_DIR})
target_link_libraries(binpick_perception PUBLIC binpick::hw
                                         PRIVATE binpick_flags ${OPENCV_LIBRARIES})
