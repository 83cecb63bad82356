amorph_test(runtime_session_test LABEL runtime SOURCES session_test.cpp LIBS amorph_runtime)
amorph_test(runtime_smp_test LABEL runtime SOURCES smp_test.cpp LIBS amorph_runtime)
amorph_test(runtime_nervenet_test LABEL runtime SOURCES nervenet_test.cpp LIBS amorph_runtime)
amorph_test(runtime_kernels_test LABEL runtime SOURCES kernels_test.cpp LIBS amorph_runtime)
amorph_test(runtime_no_alloc_test LABEL runtime SOURCES no_alloc_test.cpp LIBS amorph_runtime)
if(AMORPH_RTSAN)
  amorph_test(runtime_realtime_sanitizer_test LABEL runtime SOURCES realtime_sanitizer_test.cpp
              LIBS amorph_runtime)
endif()
amorph_test(runtime_policy_file_test LABEL runtime SOURCES policy_file_test.cpp
            LIBS amorph_runtime amorph_policy_fbs)

# The policy-file fuzzer's seeds (tests/fuzz/seeds/policy_file), written by this tool.
add_executable(runtime_policy_fuzz_seeds fuzz_seeds_main.cpp)
target_link_libraries(runtime_policy_fuzz_seeds PRIVATE amorph_runtime)
target_include_directories(runtime_policy_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests)
