# binpick::perception — profiles + poses -> cloud -> patches -> pellet hypotheses, fusion and
# calibration math. It has no code yet (the perception issue builds it); the target exists so
# that the module graph is in place: perception depends on hw only.
add_library(binpick_perception INTERFACE)
add_library(binpick::perception ALIAS binpick_perception)
target_link_libraries(binpick_perception INTERFACE binpick::hw)
