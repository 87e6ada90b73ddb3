# binpick::perception — profiles + poses -> cloud -> patches -> pellet hypotheses, fusion and
# calibration math. Depends on hw only (PCL and OpenCV join with the perception issue's work).
add_library(binpick_perception
  src/cloud.cpp
  src/detect.cpp
)
add_library(binpick::perception ALIAS binpick_perception)
target_include_directories(binpick_perception
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(binpick_perception PUBLIC binpick::hw PRIVATE binpick_flags)
