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
  # The reference bodies: all 43 compiled models and trajectories against the figures of the
  # reference's own files (tests/data/reference_bodies, written by model_figures).
  amorph_test(sim_reference_bodies_test LABEL sim_bridge SOURCES reference_bodies_test.cpp
              LIBS amorph_sim)
  target_compile_definitions(sim_reference_bodies_test PRIVATE
                             AMORPH_REFERENCE_FIGURES="${PROJECT_SOURCE_DIR}/tests/data/reference_bodies")
  add_executable(model_figures model_figures_main.cpp)
  target_link_libraries(model_figures PRIVATE amorph_sim)
  target_include_directories(model_figures PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endif()

# morphology (sim_bridge/morphology): every generated model compiled by MuJoCo and checked against
# docs/reference.md; suites, limb types, task rules, one-line variants, user files; the CLI's exit
# codes.
if(TARGET amorph_morphology)
  amorph_test(sim_morphology_test LABEL sim_bridge SOURCES morphology_test.cpp
              LIBS amorph_morphology mujoco::mujoco)
endif()
if(TARGET amorph_morphology AND TARGET amorph)
  add_test(NAME sim_morphology_cli_test
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/morphology_cli_test.sh $<TARGET_FILE:amorph>)
  set_tests_properties(sim_morphology_cli_test PROPERTIES LABELS sim_bridge TIMEOUT 60)
endif()

# The RealtimeSanitizer build: Env::step / observe / reset under [[clang::nonblocking]] enforcement.
if(AMORPH_RTSAN AND TARGET amorph_sim)
  amorph_test(sim_env_realtime_test LABEL realtime SOURCES env_realtime_test.cpp LIBS amorph_sim)
endif()
