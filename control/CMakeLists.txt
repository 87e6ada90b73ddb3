# binpick::control — the pick cycle, the composition root and the `binpick` command.
add_library(binpick_control
  src/cli.cpp
  src/cli_config.cpp
  src/cli_robot.cpp
)
add_library(binpick::control ALIAS binpick_control)
target_include_directories(binpick_control
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE src)
target_link_libraries(binpick_control
  PUBLIC binpick::hw binpick::perception
  PRIVATE binpick_flags CLI11::CLI11 spdlog::spdlog)

add_executable(binpick src/main.cpp)
target_link_libraries(binpick PRIVATE binpick::control binpick_flags)
