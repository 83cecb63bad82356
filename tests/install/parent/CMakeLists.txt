# A user's project that builds amorph as a subproject (add_subdirectory, as FetchContent does) and
# links amorph::runtime; it fails to configure if amorph leaks settings into it
# (tests/install/install_test.sh builds it).
cmake_minimum_required(VERSION 3.25)
project(amorph_parent LANGUAGES CXX)
set(AMORPH_BUILD_SIM OFF CACHE BOOL "this user needs the runtime only")
set(AMORPH_BUILD_LCM OFF CACHE BOOL "this user needs the runtime only")
add_subdirectory(${AMORPH_SOURCE_DIR} amorph)
add_executable(act_once ${CMAKE_CURRENT_SOURCE_DIR}/../consumer/act_once.cpp)
target_link_libraries(act_once PRIVATE amorph::runtime)

if(NOT "$CACHE{CMAKE_BUILD_TYPE}" STREQUAL "")
  message(FATAL_ERROR "amorph set the parent's CMAKE_BUILD_TYPE to '$CACHE{CMAKE_BUILD_TYPE}'")
endif()
foreach(option AMORPH_BUILD_TESTS AMORPH_BUILD_TRAINER AMORPH_BUILD_BENCH AMORPH_INSTALL)
  if(${option})
    message(FATAL_ERROR "${option} defaults to ON inside another project")
  endif()
endforeach()
if(EXISTS ${CMAKE_BINARY_DIR}/generated)
  message(FATAL_ERROR "amorph wrote generated/ into the parent's build root")
endif()
