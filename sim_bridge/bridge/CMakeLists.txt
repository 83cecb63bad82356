# The bridge (amorph sim): MuJoCo robots controlled over LCM by a policy node. Built only with the
# LCM part; it uses the node library for the message checks (runtime <- sim_bridge).
if(AMORPH_BUILD_LCM AND TARGET amorph_node AND TARGET amorph_sim)
  # step_pool.cpp: the stepping threads (amorph/sim/step_pool.h), used by the bridge alone.
  add_library(amorph_bridge STATIC src/bridge.cpp src/step_pool.cpp)
  target_include_directories(amorph_bridge PUBLIC include)
  target_link_libraries(amorph_bridge PUBLIC amorph_sim amorph_node lcm::lcm)
endif()
