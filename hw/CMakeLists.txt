# binpick::hw — poses and frames, the device interfaces and the data that crosses them, the KR 5
# arc kinematic model, the cell configuration. (The real drivers join here in later issues.)
add_library(binpick_hw
  src/cell_config.cpp
  src/device.cpp
  src/gige_camera.cpp
  src/kr5.cpp
  src/kuka_robot.cpp
  src/pellet_posture.cpp
  src/pose.cpp
  src/pose_history.cpp
  src/robot.cpp
  src/rsi.cpp
  src/scancontrol.cpp
  src/scancontrol_sdk.cpp
  src/tool.cpp
)
add_library(binpick::hw ALIAS binpick_hw)
target_include_directories(binpick_hw PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(binpick_hw
  PUBLIC Eigen3::Eigen
  PRIVATE binpick_flags yaml-cpp spdlog::spdlog)
target_compile_definitions(binpick_hw PRIVATE
  BINPICK_DEFAULT_CONFIG="${BINPICK_SCENES_DIR}/cell.yaml")

# The GigE Vision camera driver: Aravis 0.8 (Debian's libaravis-dev), privately.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
target_link_libraries(binpick_hw PRIVATE PkgConfig::ARAVIS)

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
  target_include_directories(binpick_hw PRIVATE ${SCANCONTROL_INCLUDE_DIR})
  target_link_libraries(binpick_hw PRIVATE ${SCANCONTROL_LLT_LIBRARY} ${SCANCONTROL_MESCAN_LIBRARY})
  target_compile_definitions(binpick_hw PRIVATE BINPICK_WITH_SCANCONTROL_SDK=1)
endif()
