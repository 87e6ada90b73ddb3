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
