# sim_bridge tests; each block is added by the part it tests.

# env (sim_bridge/env): tokens, actions, rewards, terminations, determinism, MJCF checks, and
# the no-allocation proof (its own executable: it replaces the program's allocator).
if(TARGET amorph_sim)
  amorph_test(sim_env_test LABEL sim_bridge SOURCES env_test.cpp LIBS amorph_sim)
  amorph_test(sim_env_no_alloc_test LABEL sim_bridge SOURCES env_no_alloc_test.cpp LIBS amorph_sim)
endif()
