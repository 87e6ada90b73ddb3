# binpick::control — the pick cycle (cell controller, grasp planner, boat scan), the composition
# root that makes a cell's devices (cell_factory; its twin half twin_cell), and what the commands
# write (report, pictures, configuration edits). The `binpick` command line is cli/ (binpick_cli).
add_library(binpick_control
  src/boat_scan.cpp
  src/campaign.cpp
  src/calibration_session.cpp
  src/calibration_sweeps.cpp
  src/calibration_views.cpp
  src/cell_controller.cpp
  src/cell_factory.cpp
  src/clear_output.cpp
  src/scan_folder.cpp
  src/pictures.cpp
  src/config_edit.cpp
  src/device_check.cpp
  src/grasp_planner.cpp
  src/ui_bridge.cpp
  src/ui_hub.cpp
  src/ui_server.cpp
)
add_library(binpick::control ALIAS binpick_control)
target_compile_definitions(binpick_control PRIVATE
  BINPICK_KRL_PROGRAM="${CMAKE_SOURCE_DIR}/krl/OrientedPickingWithScan.src"
  BINPICK_TWIN_CONFIG="${BINPICK_SCENES_DIR}/cell.yaml")
target_include_directories(binpick_control
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE src)
target_link_libraries(binpick_control
  PUBLIC binpick::hw binpick::perception
  PRIVATE binpick_flags binpick::drivers binpick::krl spdlog::spdlog nlohmann_json::nlohmann_json
          Boost::headers Threads::Threads)
# Bullet in double precision (Debian's bullet-float64): the planner works in metres, where
# single precision's margins are coarse. Its headers stay in grasp_planner.cpp.
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
target_link_libraries(binpick_control PRIVATE PkgConfig::BULLET)


# The twin's half of the composition root, when the twin is built.
if(BINPICK_WITH_TWIN)
  target_sources(binpick_control PRIVATE src/evaluation.cpp src/twin_cell.cpp src/twin_output.cpp
                                        src/twin_scan.cpp)
  target_link_libraries(binpick_control PRIVATE binpick::twin)
  target_compile_definitions(binpick_control PRIVATE BINPICK_WITH_TWIN=1)
endif()

# binpick_cli — the command line: parses, calls the libraries, prints. Which commands a build has
# is chosen here: with the twin, scene, scan, clear (twin, KUKA twin, cell) and eval-perception
# (cli/twin_commands.cpp); without it, clear on the cell only (cli/cell_commands.cpp).
add_library(binpick_cli
  cli/cli.cpp
  cli/cli_numbers.cpp
  cli/cli_calibrate.cpp
  cli/cli_clear_cell.cpp
  cli/cli_config.cpp
  cli/cli_detect.cpp
  cli/cli_devices.cpp
  cli/cli_krl.cpp
  cli/cli_robot.cpp
  cli/cli_ui.cpp
  cli/interrupts.cpp
)
target_include_directories(binpick_cli PRIVATE cli src)
target_link_libraries(binpick_cli
  PUBLIC binpick::control
  PRIVATE binpick_flags binpick::drivers binpick::krl CLI11::CLI11 spdlog::spdlog
          nlohmann_json::nlohmann_json)
if(BINPICK_WITH_TWIN)
  target_sources(binpick_cli PRIVATE cli/twin_commands.cpp cli/cli_campaign.cpp cli/cli_clear.cpp
                                     cli/cli_perception.cpp cli/cli_scan.cpp cli/cli_scene.cpp)
  target_link_libraries(binpick_cli PRIVATE binpick::twin)
else()
  target_sources(binpick_cli PRIVATE cli/cell_commands.cpp)
endif()

add_executable(binpick cli/main.cpp)
target_link_libraries(binpick PRIVATE binpick_cli binpick_flags)

# The operator page's front end (ui/): bundled by esbuild from the npm packages that ci/setup
# installs with `npm ci` (ui/package-lock.json), into ui/ beside the binary, where `binpick ... --ui`
# serves it from. Without node_modules (npm not run) the page is not built and the server says so.
set(BINPICK_UI_SRC "${CMAKE_CURRENT_SOURCE_DIR}/ui")
set(BINPICK_UI_OUT "${CMAKE_CURRENT_BINARY_DIR}/ui")
find_program(BINPICK_NODE node)
if(BINPICK_NODE AND EXISTS "${BINPICK_UI_SRC}/node_modules/esbuild")
  file(GLOB BINPICK_UI_SOURCES CONFIGURE_DEPENDS "${BINPICK_UI_SRC}/src/*")
  add_custom_command(
    OUTPUT "${BINPICK_UI_OUT}/app.js" "${BINPICK_UI_OUT}/index.html" "${BINPICK_UI_OUT}/app.css"
    COMMAND "${BINPICK_NODE}" "${BINPICK_UI_SRC}/build.mjs" "${BINPICK_UI_OUT}"
    DEPENDS ${BINPICK_UI_SOURCES} "${BINPICK_UI_SRC}/build.mjs" "${BINPICK_UI_SRC}/package-lock.json"
    WORKING_DIRECTORY "${BINPICK_UI_SRC}"
    COMMENT "Bundling the operator page (esbuild)"
    VERBATIM)
  add_custom_target(binpick_ui ALL DEPENDS "${BINPICK_UI_OUT}/app.js")
  set(BINPICK_UI_BUILT ON CACHE INTERNAL "")
else()
  message(STATUS "binpick: the operator page is not built (no node, or no ${BINPICK_UI_SRC}/node_modules: run npm ci there)")
  set(BINPICK_UI_BUILT OFF CACHE INTERNAL "")
endif()
