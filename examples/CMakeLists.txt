# Tiny programs, one concept each: the way in for a newcomer after the README.
add_executable(policy_step policy_step.cpp)           # load a policy, act once
target_link_libraries(policy_step PRIVATE amorph_runtime)
if(TARGET amorph_sim)
  add_executable(env_step env_step.cpp)               # one robot in MuJoCo: tokens, step, reward
  target_link_libraries(env_step PRIVATE amorph_sim)
endif()
if(TARGET amorph_node)
  add_executable(lcm_round_trip lcm_round_trip.cpp)   # one observation out, one action back
  target_link_libraries(lcm_round_trip PRIVATE amorph_node)
endif()
