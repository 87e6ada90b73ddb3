# binpick::hw — the vocabulary every other module speaks: poses, frames and time, the device
# interfaces and the data that crosses them, the KR 5 arc kinematic model, the cell configuration
# (reader, schema, scanner catalogue), the RSI documents. No driver and no vendor library here:
# perception and the twin build on it alone.
add_library(binpick_hw
  src/cell_config.cpp
  src/config_reader.cpp
  src/scanner_catalogue.cpp
  src/device.cpp
  src/kr5.cpp
  src/pellet_posture.cpp
  src/pose.cpp
  src/png.cpp
  src/picture.cpp
  src/numbers.cpp
  src/files.cpp
  src/pose_history.cpp
  src/robot.cpp
  src/rsi.cpp
  src/tool.cpp
)
add_library(binpick::hw ALIAS binpick_hw)
target_include_directories(binpick_hw PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(binpick_hw
  PUBLIC Eigen3::Eigen
  PRIVATE binpick_flags yaml-cpp spdlog::spdlog)
target_compile_definitions(binpick_hw PRIVATE
  BINPICK_DEFAULT_CONFIG="${BINPICK_SCENES_DIR}/cell.yaml")
# PNG pictures (hw/png.hpp), the only user of lodepng.
find_path(LODEPNG_INCLUDE_DIR lodepng.h REQUIRED)
find_library(LODEPNG_LIBRARY lodepng REQUIRED)
target_include_directories(binpick_hw PRIVATE ${LODEPNG_INCLUDE_DIR})
target_link_libraries(binpick_hw PRIVATE ${LODEPNG_LIBRARY})

# binpick::krl — KUKA's robot language: the front end (lexer, parser, krl::Resolve behind
# `binpick krl check`), the built-ins the virtual controller models, and the interpreter that runs
# a program against a krl::Machine. No twin here: `krl check` works in a build without it.
add_library(binpick_krl
  src/krl_builtins.cpp
  src/krl_check.cpp
  src/krl_interpreter.cpp
  src/krl_lexer.cpp
  src/krl_parser.cpp
)
add_library(binpick::krl ALIAS binpick_krl)
target_link_libraries(binpick_krl PUBLIC binpick::hw PRIVATE binpick_flags)

# binpick::drivers — the cell's devices: the KUKA RSI driver, the GigE Vision camera (Aravis 0.8,
# Debian's libaravis-dev, privately) and the scanCONTROL scanner. Only the composition root and
# the device commands link it.
add_library(binpick_drivers
  src/gige_camera.cpp
  src/kuka_robot.cpp
  src/scancontrol.cpp
  src/scancontrol_sdk.cpp
)
add_library(binpick::drivers ALIAS binpick_drivers)
target_link_libraries(binpick_drivers
  PUBLIC binpick::hw
  PRIVATE binpick_flags spdlog::spdlog)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
target_link_libraries(binpick_drivers PRIVATE PkgConfig::ARAVIS)

# The scanCONTROL SDK is the vendor's and proprietary: never in this repository, linked only when
# the site has installed it and asks for it.
option(BINPICK_WITH_SCANCONTROL_SDK "Build the scanCONTROL driver against Micro-Epsilon's Linux SDK"
       OFF)
if(BINPICK_WITH_SCANCONTROL_SDK)
  find_path(SCANCONTROL_INCLUDE_DIR llt.h PATH_SUFFIXES libllt)
  find_library(SCANCONTROL_LLT_LIBRARY llt)
  find_library(SCANCONTROL_MESCAN_LIBRARY mescan)
  if(NOT SCANCONTROL_INCLUDE_DIR OR NOT SCANCONTROL_LLT_LIBRARY OR NOT SCANCONTROL_MESCAN_LIBRARY)
    message(FATAL_ERROR "BINPICK_WITH_SCANCONTROL_SDK: Micro-Epsilon's Linux SDK was not found "
                        "(llt.h: ${SCANCONTROL_INCLUDE_DIR}, libllt: ${SCANCONTROL_LLT_LIBRARY}, "
                        "libmescan: ${SCANCONTROL_MESCAN_LIBRARY}); install it or set "
                        "CMAKE_PREFIX_PATH to where it is")
  endif()
  target_include_directories(binpick_drivers PRIVATE ${SCANCONTROL_INCLUDE_DIR})
  target_link_libraries(binpick_drivers PRIVATE ${SCANCONTROL_LLT_LIBRARY} ${SCANCONTROL_MESCAN_LIBRARY})
  target_compile_definitions(binpick_drivers PRIVATE BINPICK_WITH_SCANCONTROL_SDK=1)
endif()
