# A project of a user of amorph: built against an installed amorph with find_package only
# (tests/install/install_test.sh installs it into a temporary prefix and builds this).
cmake_minimum_required(VERSION 3.16)
project(amorph_consumer LANGUAGES CXX)
find_package(amorph 0.1 REQUIRED)
add_executable(act_once act_once.cpp)
target_link_libraries(act_once PRIVATE amorph::runtime)
if(TARGET amorph::node)
  add_executable(sign_once sign_once.cpp)
  target_link_libraries(sign_once PRIVATE amorph::node)
endif()
