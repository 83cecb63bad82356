# The MuJoCo environment: tokens, actions, rewards, terminations, reset noise (include/amorph/sim/env.h).
add_library(amorph_sim STATIC src/env.cpp)
target_include_directories(amorph_sim PUBLIC include)
# amorph_runtime for amorph/realtime.h only (the dependency points runtime <- sim_bridge).
target_link_libraries(amorph_sim PUBLIC amorph_runtime mujoco::mujoco)
if(TARGET amorph_morphology)
  target_link_libraries(amorph_sim PUBLIC amorph_morphology)
else()
  # TEMPORARY while sim_bridge/morphology lands: its header only.
  target_include_directories(amorph_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../morphology/include)
endif()
set_target_properties(amorph_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
