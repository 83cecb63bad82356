# The `amorph` command-line program. Each part adds its subcommands (cmd_<name>.cpp) when that
# part is built; main.cpp lists them under the matching AMORPH_HAVE_<PART> macro.
configure_file(version.h.in ${AMORPH_GENERATED_DIR}/version.h @ONLY)
# The option parser of every command (args.h), on CLI11 (header-only; used inside args.cpp only).
find_package(CLI11 2.1 REQUIRED CONFIG)
add_library(amorph_cli_args STATIC args.cpp)
target_include_directories(amorph_cli_args PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(amorph_cli_args PRIVATE CLI11::CLI11)

add_executable(amorph main.cpp cmd_inspect.cpp cmd_act.cpp cmd_bench.cpp cmd_upgrade.cpp
               stdio_paths.cpp tokens_text.cpp)
target_include_directories(amorph PRIVATE ${AMORPH_GENERATED_DIR})
target_link_libraries(amorph PRIVATE amorph_runtime amorph_cli_args)

# Each part's subcommands, added when the part's library target exists:
#   if(TARGET amorph_morphology)
#     target_sources(amorph PRIVATE cmd_morphologies.cpp cmd_xml.cpp)
#     target_link_libraries(amorph PRIVATE amorph_morphology)
#     target_compile_definitions(amorph PRIVATE AMORPH_HAVE_MORPHOLOGY=1)
#   endif()
# and main.cpp lists the commands under #ifdef AMORPH_HAVE_MORPHOLOGY.

# sim_bridge/morphology: amorph morphologies, amorph xml.
if(TARGET amorph_morphology)
  target_sources(amorph PRIVATE cmd_morphologies.cpp cmd_xml.cpp)
  target_link_libraries(amorph PRIVATE amorph_morphology)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_MORPHOLOGY=1)
endif()

# sim_bridge/env: amorph rollout, amorph render.
if(TARGET amorph_sim)
  target_sources(amorph PRIVATE cmd_rollout.cpp cmd_render.cpp sim_driver.cpp)
  target_link_libraries(amorph PRIVATE amorph_sim)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_SIM_ENV=1)
endif()

# runtime/node: amorph serve (the LCM policy node; builds without MuJoCo and the trainer), amorph
# replay (a recorded LCM log through a policy).
if(TARGET amorph_node)
  target_sources(amorph PRIVATE cmd_serve.cpp cmd_keygen.cpp cmd_replay.cpp lcm_log.cpp)
  target_link_libraries(amorph PRIVATE amorph_node)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_LCM=1)
endif()
# sim_bridge/bridge: amorph sim (MuJoCo robots over LCM).
if(TARGET amorph_bridge)
  target_sources(amorph PRIVATE cmd_sim.cpp)
  target_link_libraries(amorph PRIVATE amorph_bridge)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_BRIDGE=1)
endif()

# trainer/td3: amorph train, amorph eval, amorph curves, amorph attention.
if(TARGET amorph_trainer)
  target_sources(amorph PRIVATE cmd_train.cpp cmd_eval.cpp cmd_curves.cpp)
  # amorph attention: the paper's attention analysis (rollouts through sim_driver.cpp).
  target_sources(amorph PRIVATE cmd_attention.cpp)
  # amorph experiment: grids of train runs as child processes (child_process.cpp), their summary.
  target_sources(amorph PRIVATE cmd_experiment.cpp child_process.cpp)
  target_link_libraries(amorph PRIVATE amorph_trainer)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_TRAINER=1)
  target_link_libraries(amorph PRIVATE amorph_mpi_launcher)
endif()
# trainer/mpi: `mpirun -n K amorph train` and `amorph experiment` over MPI ranks.
if(TARGET amorph_mpi)
  target_link_libraries(amorph PRIVATE amorph_mpi)
  target_compile_definitions(amorph PRIVATE AMORPH_HAVE_MPI=1)
endif()

# Man pages and bash completion, generated from the help text after each link (tools/cli_docs.py):
# build/share/man1/amorph*.1 and build/share/bash-completion/amorph (cmake/install.cmake
# installs them from there). Not when cross-compiling: the program cannot run on the build
# machine, and the pages are the same for every target (a native build makes them).
find_program(AMORPH_PYTHON3 python3 HINTS /usr/bin)  # Debian's before a PATH shim (pyenv)
if(CMAKE_CROSSCOMPILING)
  message(STATUS "amorph: cross-compiling, so no man pages or bash completion")
elseif(AMORPH_PYTHON3)
  set(AMORPH_CLI_DOCS_DIR ${PROJECT_BINARY_DIR}/share)
  add_custom_command(
    OUTPUT ${AMORPH_CLI_DOCS_DIR}/man1/amorph.1 ${AMORPH_CLI_DOCS_DIR}/bash-completion/amorph
    COMMAND ${AMORPH_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/cli_docs.py --amorph $<TARGET_FILE:amorph>
            --out ${AMORPH_CLI_DOCS_DIR}
    DEPENDS amorph ${PROJECT_SOURCE_DIR}/tools/cli_docs.py
    COMMENT "Man pages and bash completion from amorph's help text")
  add_custom_target(cli_docs ALL
    DEPENDS ${AMORPH_CLI_DOCS_DIR}/man1/amorph.1 ${AMORPH_CLI_DOCS_DIR}/bash-completion/amorph)
else()
  message(STATUS "amorph: no python3, so no man pages or bash completion")
endif()
