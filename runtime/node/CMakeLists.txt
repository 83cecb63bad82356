# The policy node (amorph serve): the runtime served over LCM. Depends on amorph_runtime, LCM
# and libsodium only: no MuJoCo, no trainer, so that a robot can build it with
# -DAMORPH_BUILD_SIM=OFF.
find_package(Threads REQUIRED)
# libsodium: the MACs of authenticated control (auth.h). Debian's libsodium-dev ships a .pc file
# but no CMake config.
find_path(SODIUM_INCLUDE_DIR sodium.h REQUIRED)
find_library(SODIUM_LIBRARY sodium REQUIRED)
add_library(amorph_node STATIC
  src/auth.cpp
  src/messages.cpp
  src/observation_board.cpp
  src/receiver.cpp
  src/udpm_receiver.cpp
  src/udpm_sender.cpp
  src/inference.cpp
  src/policy_node.cpp)
target_include_directories(amorph_node PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(amorph_node PRIVATE ${SODIUM_INCLUDE_DIR})
target_link_libraries(amorph_node PUBLIC amorph_runtime amorph_lcm_types lcm::lcm Threads::Threads
                      PRIVATE ${SODIUM_LIBRARY})
target_compile_options(amorph_node PRIVATE -Werror=switch)  # a Drop reason without a name
set_target_properties(amorph_node PROPERTIES EXPORT_NAME node)
add_library(amorph::node ALIAS amorph_node)
