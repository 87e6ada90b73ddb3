# binpick::hw — poses and frames, the device interfaces and the data that crosses them, the KR 5
# arc kinematic model, the cell configuration. (The real drivers join here in later issues.)
add_library(binpick_hw
  src/cell_config.cpp
  src/device.cpp
  src/kr5.cpp
  src/pellet_posture.cpp
  src/pose.cpp
  src/pose_history.cpp
  src/robot.cpp
  src/tool.cpp
)
add_library(binpick::hw ALIAS binpick_hw)
target_include_directories(binpick_hw PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(binpick_hw
  PUBLIC Eigen3::Eigen
  PRIVATE binpick_flags yaml-cpp spdlog::spdlog)
target_compile_definitions(binpick_hw PRIVATE
  BINPICK_DEFAULT_CONFIG="${BINPICK_SCENES_DIR}/cell.yaml")
