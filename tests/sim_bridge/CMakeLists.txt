# sim_bridge tests; each block is added by the part it tests.

# env (sim_bridge/env): tokens, actions, rewards, terminations, determinism, MJCF checks, and
# the no-allocation proof (its own executable: it replaces the program's allocator).
if(TARGET amorph_sim)
  amorph_test(sim_env_test LABEL sim_bridge SOURCES env_test.cpp LIBS amorph_sim)
  amorph_test(sim_env_no_alloc_test LABEL sim_bridge SOURCES env_no_alloc_test.cpp LIBS amorph_sim)
  amorph_test(sim_env_morphologies_test LABEL sim_bridge SOURCES env_morphologies_test.cpp
              LIBS amorph_sim)
  amorph_test(sim_env_cli_test LABEL sim_bridge SOURCES env_cli_test.cpp LIBS amorph_runtime)
  target_compile_definitions(sim_env_cli_test PRIVATE AMORPH_BINARY="$<TARGET_FILE:amorph>")
  add_dependencies(sim_env_cli_test amorph)
endif()
