# Fuzz targets (libFuzzer, clang): the parsers of everything that comes from outside, built in
# their own tree with AddressSanitizer and UBSan (-DAMORPH_FUZZ=ON; tools/fuzz.sh builds and runs
# them, CI for a bounded time). Each reads its seeds from tests/fuzz/seeds/<name>/.
function(amorph_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS;INCLUDES" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_include_directories(${name} PRIVATE ${F_INCLUDES})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers ${name})
endfunction()

add_custom_target(fuzzers)
amorph_fuzzer(policy_file_fuzz SOURCES policy_file_fuzz.cpp LIBS amorph_runtime)
amorph_fuzzer(tokens_text_fuzz SOURCES tokens_text_fuzz.cpp ${PROJECT_SOURCE_DIR}/cli/tokens_text.cpp
              LIBS amorph_runtime INCLUDES ${PROJECT_SOURCE_DIR}/cli)
if(TARGET amorph_morphology)
  amorph_fuzzer(mjcf_fuzz SOURCES mjcf_fuzz.cpp LIBS amorph_morphology
                INCLUDES ${PROJECT_SOURCE_DIR}/sim_bridge/morphology/src)
endif()
if(TARGET amorph_node)
  amorph_fuzzer(lcm_messages_fuzz SOURCES lcm_messages_fuzz.cpp LIBS amorph_node)
endif()
