find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(binpick_unit_tests
  hw/cell_config_test.cpp
  hw/device_test.cpp
  hw/kr5_test.cpp
  hw/pose_history_test.cpp
  hw/pose_test.cpp
  control/cli_test.cpp
)
target_link_libraries(binpick_unit_tests PRIVATE binpick::hw binpick::control binpick_flags
                                                 GTest::gtest GTest::gtest_main)
target_compile_definitions(binpick_unit_tests PRIVATE
  BINPICK_SCENES_DIR="${BINPICK_SCENES_DIR}")
gtest_discover_tests(binpick_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

if(BINPICK_WITH_TWIN)
  add_executable(binpick_twin_tests
    twin/arm_model_test.cpp
  )
  target_link_libraries(binpick_twin_tests PRIVATE binpick::twin binpick_flags GTest::gtest
                                                   GTest::gtest_main)
  gtest_discover_tests(binpick_twin_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS twin)
endif()

# The executable itself: exit codes and output as a script sees them.
set(binpick_exe $<TARGET_FILE:binpick>)
add_test(NAME cli.fk_reference_pose
         COMMAND binpick robot fk 0 -90 90 0 90 0 --flange)
set_tests_properties(cli.fk_reference_pose PROPERTIES LABELS cli
                     PASS_REGULAR_EXPRESSION "flange \\(mm, deg\\):  X 800.00 Y 0.00 Z 1005.00")
add_test(NAME cli.ik_unreachable_exits_4
         COMMAND sh -c "${binpick_exe} robot ik 2500 0 800 0 0 180 --flange; test $? -eq 4")
set_tests_properties(cli.ik_unreachable_exits_4 PROPERTIES LABELS cli)
add_test(NAME cli.config_check_default
         COMMAND binpick config check ${BINPICK_SCENES_DIR}/cell.yaml)
set_tests_properties(cli.config_check_default PROPERTIES LABELS cli
                     PASS_REGULAR_EXPRESSION ": ok \\(cell 'binpick-twin'\\)")

# Benchmarks: built with the tests, run by ci/bench (not by ctest: timings are not assertions).
find_package(benchmark REQUIRED)
add_executable(binpick_bench
  bench/bench_main.cpp
  bench/kinematics_bench.cpp
)
target_link_libraries(binpick_bench PRIVATE binpick::hw binpick_flags benchmark::benchmark)
