# The runtime: load a policy file, run the transformer. Depends on flatbuffers (and Eigen, header
# only, for users who map its buffers) and nothing else of this project.
add_library(amorph_runtime STATIC
  src/crc32.cpp
  src/kernels_reference.cpp
  src/policy.cpp
  src/policy_writer.cpp
  src/session.cpp
  src/status.cpp)
target_include_directories(amorph_runtime PUBLIC include)
target_link_libraries(amorph_runtime PUBLIC flatbuffers::flatbuffers Eigen3::Eigen PRIVATE amorph_policy_fbs)
set_target_properties(amorph_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON)

if(AMORPH_BUILD_LCM)
  add_subdirectory(node)
endif()
