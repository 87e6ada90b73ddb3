find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(binpick_unit_tests
  hw/cell_config_test.cpp
  hw/device_test.cpp
  hw/kr5_test.cpp
  hw/krl_constants_test.cpp
  hw/kuka_robot_test.cpp
  hw/png_test.cpp
  hw/picture_test.cpp
  hw/numbers_test.cpp
  hw/files_test.cpp
  hw/pose_history_test.cpp
  hw/pose_test.cpp
  hw/rsi_test.cpp
  hw/scancontrol_test.cpp
  control/campaign_test.cpp
  control/cell_controller_test.cpp
  control/cli_test.cpp
  control/config_edit_test.cpp
  control/scan_folder_test.cpp
  control/grasp_planner_test.cpp
  control/ui_server_test.cpp
  control/ui_test.cpp
  perception/calibration_test.cpp
  perception/cloud_test.cpp
  perception/detect_test.cpp
  perception/fusion_test.cpp
  perception/image_test.cpp
)
target_link_libraries(binpick_unit_tests PRIVATE binpick::hw binpick::drivers binpick::perception binpick_cli binpick_flags
                                                 GTest::gtest GTest::gtest_main)
target_compile_definitions(binpick_unit_tests PRIVATE
  BINPICK_SCENES_DIR="${BINPICK_SCENES_DIR}" BINPICK_KRL_DIR="${PROJECT_SOURCE_DIR}/krl"
  BINPICK_WITH_SCANCONTROL_SDK=$<BOOL:${BINPICK_WITH_SCANCONTROL_SDK}>)
target_include_directories(binpick_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                                      ${PROJECT_SOURCE_DIR}/control/src ${PROJECT_SOURCE_DIR}/control/cli
                                                      ${PROJECT_SOURCE_DIR}/hw/src ${PROJECT_SOURCE_DIR}/perception/src)
gtest_discover_tests(binpick_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# The GigE Vision camera against Aravis's fake camera on 127.0.0.1: one fake at a time (UDP 3956),
# so these tests, and the command-line tests that start one, hold the resource lock gige_fake.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
add_executable(binpick_gige_tests hw/gige_camera_test.cpp)
target_link_libraries(binpick_gige_tests PRIVATE binpick::drivers binpick_flags PkgConfig::ARAVIS
                                                 GTest::gtest GTest::gtest_main)
gtest_discover_tests(binpick_gige_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gige RESOURCE_LOCK gige_fake)

if(BINPICK_WITH_TWIN)
  add_executable(binpick_twin_tests
    twin/arm_model_test.cpp
    twin/calibrate_command_test.cpp
    twin/campaign_command_test.cpp
    twin/cell_world_test.cpp
    twin/clear_test.cpp
    twin/dry_run_test.cpp
    twin/evaluation_test.cpp
    twin/krl_interpreter_test.cpp
    twin/krl_parser_test.cpp
    twin/virtual_controller_test.cpp
    twin/scan_command_test.cpp
    twin/scene_command_test.cpp
    twin/sim_robot_test.cpp
    twin/sim_camera_test.cpp
    twin/sim_scanner_test.cpp
  )
  target_link_libraries(binpick_twin_tests PRIVATE binpick::twin binpick::drivers binpick_cli binpick_flags
                                                   nlohmann_json::nlohmann_json GTest::gtest
                                                   GTest::gtest_main)
  target_compile_definitions(binpick_twin_tests PRIVATE BINPICK_SCENES_DIR="${BINPICK_SCENES_DIR}"
                             BINPICK_KRL_DIR="${PROJECT_SOURCE_DIR}/krl"
                             BINPICK_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  # The clearing tests build the twin's cell as binpick clear does (control/src/twin_cell.hpp).
  target_include_directories(binpick_twin_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                                        ${PROJECT_SOURCE_DIR}/control/src ${PROJECT_SOURCE_DIR}/control/cli)
  target_compile_definitions(binpick_twin_tests PRIVATE BINPICK_WITH_TWIN=1)
  # The long twin tests (whole boats, the calibration chain, a campaign, the hundred-pellet piles:
  # ten seconds or more each here, minutes under a sanitizer) carry the label `long` instead:
  # ci/sanitize leaves them out (-LE long), since each repeats code paths the shorter twin tests
  # already run under the sanitizer. A new test of that kind belongs in this list.
  set(binpick_long_twin_tests
      CalibrateCommand.EachStepFindsTheTwinAsBuiltWithinTheTolerances
      CampaignCommand.*
      ClearCommand.ClearsASeeded20PelletBoatWithNothingLostAndNoCollision
      ClearCommand.ClearsABoatOnTheCalibratedAsBuiltTwin
      ClearCommand.WithFusionOnEveryScansPelletsAreWeighedAgainstTheImageAndTheBoatCleared
      ClearFaults.APelletThatSlipsInTheCupJamsAtTheMouthAndIsTakenOutAndInsertedAgain
      ClearFaults.APelletKnockedByAPickIsSeenInTheImageAndNotPickedWhereItWas
      Seeds/HundredPelletPile.*)
  list(JOIN binpick_long_twin_tests ":" binpick_long_filter)
  gtest_discover_tests(binpick_twin_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-${binpick_long_filter}"
                       PROPERTIES LABELS twin)
  # (one label: gtest_discover_tests passes a list of them on as separate properties)
  gtest_discover_tests(binpick_twin_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${binpick_long_filter}"
                       PROPERTIES LABELS long)
endif()

# The executable itself, as a script sees it: exit code and output both checked
# (PASS_REGULAR_EXPRESSION alone would ignore the exit code).
function(binpick_cli_test name expected_exit pattern)
  # sh -c SCRIPT NAME EXIT PATTERN COMMAND...: arguments pass through untouched by quoting.
  add_test(NAME cli.${name}
           COMMAND sh -c [=[expected=$1; pattern=$2; shift 2; out=$("$@" 2>&1); code=$?
printf '%s\n' "$out"; echo "exit code $code, expected $expected"
test "$code" -eq "$expected" && printf '%s\n' "$out" | grep -qF -e "$pattern"]=]
                   cli_test ${expected_exit} ${pattern} $<TARGET_FILE:binpick> ${ARGN})
  set_tests_properties(cli.${name} PROPERTIES LABELS cli)
endfunction()
binpick_cli_test(fk_reference_pose 0 "flange (mm, deg):  X 800.00 Y 0.00 Z 1005.00"
                 robot fk 0 -90 90 0 90 0 --flange)
binpick_cli_test(ik_unreachable 4 "unreachable: out of reach"
                 robot ik 2500 0 800 0 0 180 --flange)
binpick_cli_test(config_check_default 0 ": ok (cell 'binpick-twin')"
                 config check ${BINPICK_SCENES_DIR}/cell.yaml)
binpick_cli_test(config_check_missing 3 "cannot open cell configuration"
                 config check /nonexistent/cell.yaml)
binpick_cli_test(usage_error 2 "Run with --help"
                 robot fk 1 2 3)
binpick_cli_test(clear_fusion_flags_both 2 "give one, not both"
                 clear --fusion --no-fusion)
binpick_cli_test(ui_address_not_ipv4 2 "'localhost' is not an IPv4 address"
                 clear --ui localhost:8080)
binpick_cli_test(ui_port_out_of_range 2 "'65536' is outside 0 to 65535"
                 ui --ui 127.0.0.1:65536)
binpick_cli_test(ui_token_too_short 2 "a token needs at least 16"
                 clear --ui 127.0.0.2:0 --ui-token tooshort)
binpick_cli_test(ui_token_needs_ui 2 "--ui-token requires --ui"
                 clear --ui-token 0123456789abcdef)

# Benchmarks: built with the tests, run by ci/bench (not by ctest: timings are not assertions).
find_package(benchmark REQUIRED)
add_executable(binpick_bench
  bench/bench_main.cpp
  bench/kinematics_bench.cpp
  bench/kuka_bench.cpp
)
target_link_libraries(binpick_bench PRIVATE binpick::hw binpick::drivers binpick::perception binpick_flags
                                            benchmark::benchmark)
target_include_directories(binpick_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(BINPICK_WITH_TWIN)
  target_sources(binpick_bench PRIVATE bench/twin_bench.cpp bench/sensor_bench.cpp
                                       bench/perception_bench.cpp bench/pcl_baseline.cpp)
  # PCL only for the baseline pipeline, and only in its file's target; its headers as system
  # headers (their warnings are not ours).
  # (Found by hand: Debian 12's PCLConfig.cmake pulls in all of VTK, whose targets name MPI.)
  find_path(PCL_INCLUDE_DIR pcl/point_cloud.h PATH_SUFFIXES pcl-1.13 REQUIRED)
  set(binpick_pcl_libraries)
  foreach(module common filters features search kdtree octree sample_consensus segmentation)
    find_library(PCL_${module}_LIBRARY pcl_${module} REQUIRED)
    list(APPEND binpick_pcl_libraries ${PCL_${module}_LIBRARY})
  endforeach()
  find_library(LZ4_LIBRARY lz4 REQUIRED)  # FLANN's headers use it
  target_include_directories(binpick_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIR})
  target_link_libraries(binpick_bench PRIVATE ${binpick_pcl_libraries} ${LZ4_LIBRARY}
                                              binpick::perception)
  target_link_libraries(binpick_bench PRIVATE binpick::twin binpick_cli nlohmann_json::nlohmann_json)
  target_compile_definitions(binpick_bench PRIVATE BINPICK_SCENES_DIR="${BINPICK_SCENES_DIR}")
  target_include_directories(binpick_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# The real-device commands without devices: the dry run lists each missing one and exits 4 within
# seconds; the grabs refuse a twin configuration; then the camera commands against the fake
# GigE Vision camera process.
binpick_cli_test(dry_run_nothing_connected 4 "4 problems: the cell is not ready to clear."
                 clear --config ${BINPICK_SCENES_DIR}/site-example.yaml --dry-run --robot-wait-s 0.5)
set_tests_properties(cli.dry_run_nothing_connected PROPERTIES TIMEOUT 30)
binpick_cli_test(devices_not_found 4 "a configured device was not found"
                 devices --config ${BINPICK_SCENES_DIR}/site-example.yaml)
set_tests_properties(cli.devices_not_found PROPERTIES TIMEOUT 60)
binpick_cli_test(camera_grab_needs_basler 3 "camera.backend is twin"
                 camera grab --config ${BINPICK_SCENES_DIR}/cell.yaml --out /dev/null)
binpick_cli_test(scanner_grab_without_sdk 1 "built without the scanCONTROL SDK"
                 scanner grab --config ${BINPICK_SCENES_DIR}/site-example.yaml --out ${CMAKE_CURRENT_BINARY_DIR}/scanner_grab)
binpick_cli_test(clear_refuses_an_uncalibrated_cell 3 "still the identity or the twin's nominal values"
                 clear --config ${BINPICK_SCENES_DIR}/site-example.yaml --report ${CMAKE_CURRENT_BINARY_DIR}/clear_cell)
add_test(NAME cli.fake_camera
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/hw/fake_camera_cli.sh $<TARGET_FILE:binpick>
                 ${BINPICK_SCENES_DIR}/site-example.yaml ${CMAKE_CURRENT_BINARY_DIR}/fake_camera)
set_tests_properties(cli.fake_camera PROPERTIES LABELS cli RESOURCE_LOCK gige_fake TIMEOUT 60)

if(BINPICK_WITH_TWIN)  # the interpreter is the twin's
binpick_cli_test(krl_check_program 0 "OrientedPickingWithScan.src: ok, 14 routines"
                 krl check ${PROJECT_SOURCE_DIR}/krl/OrientedPickingWithScan.src
                 ${PROJECT_SOURCE_DIR}/krl/OrientedPickingWithScan.dat)
binpick_cli_test(krl_check_unsupported 1 "unsupported.src:4: 'CIRC' is not in the KRL subset"
                 krl check ${CMAKE_CURRENT_SOURCE_DIR}/twin/krl/unsupported.src)
binpick_cli_test(krl_check_unresolved 1 "unresolved.src:9: unknown routine RSI_CREATE"
                 krl check ${CMAKE_CURRENT_SOURCE_DIR}/twin/krl/unresolved.src)
# The twin's strictness: krl/'s program with one mistake at a time, each caught as a KRC2 would.
add_test(NAME twin.krl_mutations
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/twin/krl_mutations.sh $<TARGET_FILE:binpick>
                 ${PROJECT_SOURCE_DIR}/krl ${CMAKE_CURRENT_BINARY_DIR}/krl_mutations)
set_tests_properties(twin.krl_mutations PROPERTIES LABELS "twin;long" TIMEOUT 900)
endif()

# The operator's page in a real browser (tests/ui/browser.mjs): Debian's chromium, headless, driven
# by playwright-core from control/ui/node_modules; each case starts binpick on a free loopback port.
find_program(BINPICK_CHROMIUM chromium PATHS /usr/bin)
if(NOT BINPICK_WITH_TWIN)
  # (the cases clear boats on the twin)
elseif(BINPICK_UI_BUILT AND BINPICK_CHROMIUM
       AND EXISTS "${PROJECT_SOURCE_DIR}/control/ui/node_modules/playwright-core")
  foreach(ui_case IN ITEMS live kuka control token)
    add_test(NAME ui.browser.${ui_case}
             COMMAND ${BINPICK_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/ui/browser.mjs ${ui_case}
                     --binpick $<TARGET_FILE:binpick> --out ${CMAKE_CURRENT_BINARY_DIR}/ui-browser
                     --scenes ${BINPICK_SCENES_DIR})
    set_tests_properties(ui.browser.${ui_case} PROPERTIES LABELS browser TIMEOUT 900
                         ENVIRONMENT BINPICK_CHROMIUM=${BINPICK_CHROMIUM})
  endforeach()
  # Each of these clears whole boats while the page watches (the label `long`, as above).
  set_tests_properties(ui.browser.live ui.browser.control PROPERTIES LABELS "browser;long")
elseif(DEFINED ENV{CI})
  message(FATAL_ERROR "binpick: the browser tests need node, control/ui/node_modules (npm ci) and "
                      "chromium; ci/setup installs them")
else()
  message(WARNING "binpick: the browser tests are left out (no node, npm ci not run, or no chromium)")
endif()

# The calibrated as-built twin that CI clears with is the one its inputs make now.
add_test(NAME scenes.calibrated_as_built_is_current
         COMMAND bash ${PROJECT_SOURCE_DIR}/ci/calibrate-twin --check)
set_tests_properties(scenes.calibrated_as_built_is_current PROPERTIES LABELS cli)
