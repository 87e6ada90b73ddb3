# binpick::twin — the MuJoCo digital twin: the KR 5 arc's model, the cell world generated from the
# configuration (arm, tool, boat, tube, pellet piles, suction), the simulated robot, and pictures
# rendered on OSMesa. The sensors and the virtual controller build on it.
add_library(binpick_twin
  src/arm_model.cpp
  src/cell_mjcf.cpp
  src/cell_world.cpp
  src/cell_world_suction.cpp
  src/cell_world_views.cpp
  src/controller_arm.cpp
  src/virtual_controller.cpp
  src/rsi_graph.cpp
  src/motion.cpp
  src/mujoco_util.cpp
  src/offscreen_renderer.cpp
  src/ray_scene.cpp
  src/sim_camera.cpp
  src/sim_robot.cpp
  src/sim_scanner.cpp
)
add_library(binpick::twin ALIAS binpick_twin)
target_include_directories(binpick_twin PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TINYXML2 REQUIRED IMPORTED_TARGET tinyxml2)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)  # offscreen OpenGL for pictures
target_link_libraries(binpick_twin
  PUBLIC binpick::hw binpick::krl
  PRIVATE binpick_flags mujoco::mujoco spdlog::spdlog PkgConfig::TINYXML2 PkgConfig::OSMESA)
target_compile_definitions(binpick_twin PRIVATE BINPICK_SCENES_DIR="${BINPICK_SCENES_DIR}")
