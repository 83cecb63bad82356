# The MuJoCo environment: tokens, actions, rewards, terminations, reset noise (include/amorph/sim/env.h).
add_library(amorph_sim STATIC src/env.cpp)
target_include_directories(amorph_sim PUBLIC include)
# amorph_runtime for amorph/realtime.h only (the dependency points runtime <- sim_bridge).
target_link_libraries(amorph_sim PUBLIC amorph_morphology amorph_runtime mujoco::mujoco)
set_target_properties(amorph_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
