cmake_minimum_required(VERSION 3.25)
project(amorph VERSION 0.1.0 LANGUAGES CXX)

# Parts. The runtime always builds; the others can be switched off, e.g. for the
# RealtimeSanitizer build (runtime only) or a robot that needs only `amorph serve`. Inside another
# project (add_subdirectory, FetchContent) the trainer, tests and benchmarks default to off.
option(AMORPH_BUILD_SIM "Build sim_bridge (needs MuJoCo)" ON)
option(AMORPH_BUILD_TRAINER "Build the trainer (needs sim_bridge)" ${PROJECT_IS_TOP_LEVEL})
option(AMORPH_BUILD_LCM "Build the LCM policy node and bridge" ON)
option(AMORPH_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(AMORPH_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(AMORPH_INSTALL "Install rules and the package files (cmake/install.cmake)" ${PROJECT_IS_TOP_LEVEL})
option(AMORPH_RTSAN "RealtimeSanitizer build: -fsanitize=realtime, clang >= 20" OFF)
option(AMORPH_FUZZ "Fuzzing build (libFuzzer + ASan + UBSan, clang): target 'fuzzers'" OFF)
# The Python module (python/, docs/python.md): AUTO builds it at top level when pybind11 and
# Python's headers are found (never inside another project); ON requires them.
set(AMORPH_BUILD_PYTHON AUTO CACHE STRING "Build the Python module amorph: AUTO, ON or OFF")
# Training over MPI (trainer/mpi/, docs/scale.md): AUTO when an MPI library is found, ON requires
# one, OFF builds without (then `amorph train` and `amorph experiment` run in one process only).
set(AMORPH_WITH_MPI AUTO CACHE STRING "Train over MPI ranks (mpirun, srun): AUTO, ON or OFF")

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)  # a parent project chooses its own
endif()
include(GNUInstallDirs)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)  # GCC 12 false positives in std::string concatenation
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

if(AMORPH_RTSAN)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "AMORPH_RTSAN needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-22)")
  endif()
  add_compile_options(-fsanitize=realtime)
  add_link_options(-fsanitize=realtime)
  add_compile_definitions(AMORPH_RTSAN=1)
endif()

if(AMORPH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "AMORPH_FUZZ needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-22)")
  endif()
  add_compile_options(-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined
                      -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(FlatBuffers 2.0 REQUIRED)

set(AMORPH_GENERATED_DIR ${PROJECT_BINARY_DIR}/generated)

if(AMORPH_BUILD_SIM)
  find_package(mujoco 2.2 REQUIRED)
  # Debian's mujoco target lists /usr/include/libqhull_r/, which does not exist.
  get_target_property(_mujoco_includes mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  list(FILTER _mujoco_includes EXCLUDE REGEX "libqhull_r")
  set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_mujoco_includes}")
endif()
if(AMORPH_BUILD_LCM)
  # LCM ships no CMake config, and its lcm.pc requires glib's .pc files: import it by hand.
  find_path(LCM_INCLUDE_DIR lcm/lcm-cpp.hpp REQUIRED)
  find_library(LCM_LIBRARY lcm REQUIRED)
  find_program(LCM_GEN lcm-gen REQUIRED)
  add_library(lcm::lcm UNKNOWN IMPORTED)
  set_target_properties(lcm::lcm PROPERTIES IMPORTED_LOCATION ${LCM_LIBRARY}
                        INTERFACE_INCLUDE_DIRECTORIES ${LCM_INCLUDE_DIR})
endif()
add_subdirectory(schemas)
add_subdirectory(runtime)
if(AMORPH_BUILD_SIM)
  add_subdirectory(sim_bridge)
endif()
if(AMORPH_BUILD_TRAINER AND AMORPH_BUILD_SIM AND EXISTS ${PROJECT_SOURCE_DIR}/trainer/CMakeLists.txt)
  add_subdirectory(trainer)
endif()
add_subdirectory(cli)
add_subdirectory(examples)
if(AMORPH_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(AMORPH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(AMORPH_BUILD_BENCH AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(AMORPH_INSTALL)
  include(cmake/install.cmake)
endif()
