# binpick::twin — placeholder until the twin issue; replaced below.
add_library(binpick_twin INTERFACE)
add_library(binpick::twin ALIAS binpick_twin)
target_link_libraries(binpick_twin INTERFACE binpick::hw mujoco::mujoco)
