# Benchmarks: programs, not tests (they report numbers; see docs/ for the measured ones). Each
# part adds its block.

# sim_bridge/env: env steps per second per core, and the token extraction's share.
if(TARGET amorph_sim)
  add_executable(env_bench env_bench.cpp)
  target_link_libraries(env_bench PRIVATE amorph_sim amorph_cli_args)
endif()

# LCM (runtime/node, sim_bridge/bridge): the transport's round trip without a policy; the full
# round-trip matrix is bench/lcm_roundtrip.sh (amorph serve + amorph sim in a namespace).
if(TARGET amorph_node)
  add_executable(lcm_pingpong lcm_pingpong.cpp)
  target_link_libraries(lcm_pingpong PRIVATE amorph_node amorph_cli_args)
  add_executable(lcm_flood lcm_flood.cpp)              # a hostile sender, for --flood
  target_link_libraries(lcm_flood PRIVATE amorph_node amorph_cli_args)
  add_executable(lcm_mac lcm_mac.cpp)                  # sign/verify cost per message
  target_link_libraries(lcm_mac PRIVATE amorph_node amorph_cli_args)
endif()

# trainer/nn: one full TD3 iteration of the C++ trainer; bench/td3_vs_torch.py runs it beside
# the same computation in PyTorch (bench/td3_vs_torch_model.py).
if(TARGET amorph_trainer)
  add_executable(td3_vs_torch td3_vs_torch.cpp)
  target_link_libraries(td3_vs_torch PRIVATE amorph_trainer amorph_cli_args)
  if(TARGET amorph_mpi)  # under mpirun: the iteration split over the ranks
    target_link_libraries(td3_vs_torch PRIVATE amorph_mpi)
    target_compile_definitions(td3_vs_torch PRIVATE AMORPH_HAVE_MPI=1)
  endif()
endif()
