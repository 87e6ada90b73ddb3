# libFuzzer targets of every parser of outside input (ci/fuzz builds them with clang, ASan and
# UBSan, and runs each on its corpus in tests/fuzz/corpus/<target>/).
foreach(target fuzz_rsi fuzz_krl fuzz_config fuzz_scan_files fuzz_scancontrol)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE binpick_flags binpick::hw)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_krl PRIVATE binpick::krl)
target_link_libraries(fuzz_scancontrol PRIVATE binpick::drivers)
target_include_directories(fuzz_scancontrol PRIVATE ${PROJECT_SOURCE_DIR}/hw/src)
target_link_libraries(fuzz_scan_files PRIVATE binpick::control binpick::perception
                                              nlohmann_json::nlohmann_json)
target_include_directories(fuzz_scan_files PRIVATE ${PROJECT_SOURCE_DIR}/control/src)
