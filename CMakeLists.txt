cmake_minimum_required(VERSION 3.25)
project(binpick VERSION 0.1.0 LANGUAGES CXX)

# ---- Options ---------------------------------------------------------------------------------
option(BINPICK_WITH_TWIN "Build the MuJoCo digital twin (binpick::twin)" ON)
option(BINPICK_WARNINGS_AS_ERRORS "Treat compiler warnings as errors (on in CI)" OFF)
set(BINPICK_SANITIZE "" CACHE STRING
    "Sanitizers to build with, comma separated (e.g. address,undefined or thread); empty for none")
option(BINPICK_BUILD_TESTS "Build the GoogleTest suites and benchmarks" ON)
option(BINPICK_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; ci/fuzz)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(BINPICK_CCACHE ccache)
if(BINPICK_CCACHE)
  message(STATUS "binpick: using ccache (${BINPICK_CCACHE})")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${BINPICK_CCACHE}")
endif()

# Flags shared by every binpick target (not leaked to consumers of installed headers).
add_library(binpick_flags INTERFACE)
target_compile_options(binpick_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                               -Wno-sign-conversion -Wnon-virtual-dtor)
if(BINPICK_WARNINGS_AS_ERRORS)
  target_compile_options(binpick_flags INTERFACE -Werror)
endif()
if(BINPICK_SANITIZE)
  target_compile_options(binpick_flags INTERFACE -fsanitize=${BINPICK_SANITIZE}
                                                 -fno-omit-frame-pointer)
  target_link_options(binpick_flags INTERFACE -fsanitize=${BINPICK_SANITIZE})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12's -Wmaybe-uninitialized is wrong under the sanitizers inside libstdc++'s
    # std::function (CLI11's regex): the main build keeps the warning as an error.
    target_compile_options(binpick_flags INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()
if(BINPICK_FUZZ)
  # Coverage for libFuzzer in every binpick library; the targets link the fuzzer's main.
  target_compile_options(binpick_flags INTERFACE -fsanitize=fuzzer-no-link)
endif()

# ---- Dependencies (Debian 12 packages; ci/setup installs them) -------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# Boost.Beast (headers only) for the operator page's HTTP and WebSocket server.
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
if(BINPICK_WITH_TWIN)
  find_package(mujoco 2.2 REQUIRED)
endif()

# The source tree's scenes/ folder: the default cell configuration and models are found there
# when binpick runs from the build tree.
set(BINPICK_SCENES_DIR "${CMAKE_CURRENT_SOURCE_DIR}/scenes")

# ---- Modules ---------------------------------------------------------------------------------
add_subdirectory(hw)
add_subdirectory(perception)
if(BINPICK_WITH_TWIN)
  add_subdirectory(twin)
endif()
add_subdirectory(control)

if(BINPICK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BINPICK_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
