# The runtime: load a policy file, run its network (any architecture). Depends on flatbuffers
# (and Eigen, header only, for users who map its buffers) and nothing else of this project.
add_library(amorph_runtime STATIC
  src/bounded_file.cpp
  src/crc32.cpp
  src/kernels_reference.cpp
  src/architectures.cpp
  src/arch/nervenet.cpp
  src/arch/smp.cpp
  src/arch/transformer.cpp
  src/policy.cpp
  src/policy_writer.cpp
  src/session.cpp
  src/status.cpp)
target_include_directories(amorph_runtime PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(amorph_runtime PUBLIC cxx_std_20)  # std::span in policy.h
# flatbuffers, Eigen and the generated policy header are used inside only: an installed
# amorph::runtime does not ask its users for them (in this tree, Eigen stays available to the
# parts that map the runtime's buffers with it).
target_link_libraries(amorph_runtime PUBLIC $<BUILD_INTERFACE:flatbuffers::flatbuffers>
                      $<BUILD_INTERFACE:Eigen3::Eigen>
                      PRIVATE $<BUILD_INTERFACE:amorph_policy_fbs>)
set_target_properties(amorph_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME runtime)
add_library(amorph::runtime ALIAS amorph_runtime)  # the same name in this tree and installed

# The SIMD kernel sets (x86-64). Only these two files get ISA flags, so the rest of the library
# runs on any x86-64; avx2_kernels() / avx512_kernels() check the CPU before handing a set out.
# AMORPH_HAVE_* tell kernels_reference.cpp not to define the null fallbacks.
option(AMORPH_SIMD_KERNELS "Build the AVX2 and AVX-512 kernel sets (x86-64)" ON)
if(AMORPH_SIMD_KERNELS AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(amorph_runtime PRIVATE src/kernels_avx2.cpp src/kernels_avx512.cpp)
  set_source_files_properties(src/kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
  set_source_files_properties(src/kernels_avx512.cpp PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mavx2;-mfma")
  target_compile_definitions(amorph_runtime PRIVATE AMORPH_HAVE_AVX2=1 AMORPH_HAVE_AVX512=1)
endif()

if(AMORPH_BUILD_LCM)
  add_subdirectory(node)
endif()
