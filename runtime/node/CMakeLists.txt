# The policy node (amorph serve): the runtime served over LCM. Depends on amorph_runtime and LCM
# only: no MuJoCo, no trainer, so that a robot can build it with -DAMORPH_BUILD_SIM=OFF.
find_package(Threads REQUIRED)
add_library(amorph_node STATIC
  src/messages.cpp
  src/observation_board.cpp
  src/receiver.cpp
  src/inference.cpp
  src/policy_node.cpp)
target_include_directories(amorph_node PUBLIC include)
target_link_libraries(amorph_node PUBLIC amorph_runtime amorph_lcm_types lcm::lcm Threads::Threads)
