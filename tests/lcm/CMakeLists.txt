# LCM: the message checks, the policy node (in process on memq://, and `amorph serve` as a
# process), the sim bridge and `amorph sim`. Tests that use udpm enter a network namespace of
# their own first (netns.h): their traffic never leaves it.
if(TARGET amorph_node)
  amorph_test(lcm_messages_test LABEL lcm SOURCES messages_test.cpp LIBS amorph_node)
  amorph_test(lcm_node_test LABEL lcm SOURCES node_test.cpp LIBS amorph_node)
  amorph_test(lcm_node_no_alloc_test LABEL lcm SOURCES node_no_alloc_test.cpp LIBS amorph_node)
  amorph_test(lcm_udpm_receiver_test LABEL lcm SOURCES udpm_receiver_test.cpp LIBS amorph_node)
  # The fuzzer's seeds (tests/fuzz/seeds/lcm_messages), written by this tool.
  add_executable(lcm_fuzz_seeds fuzz_seeds_main.cpp)
  target_link_libraries(lcm_fuzz_seeds PRIVATE amorph_node GTest::gtest)
  target_include_directories(lcm_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  # amorph serve (and, when the bridge is built, amorph sim) as processes.
  amorph_test(lcm_processes_test LABEL lcm SOURCES processes_test.cpp LIBS amorph_node)
  amorph_program(_amorph amorph)  # under the emulator when cross-compiling
  target_compile_definitions(lcm_processes_test PRIVATE AMORPH_BINARY="${_amorph}"
                             AMORPH_POLICIES_DIR="${PROJECT_SOURCE_DIR}/policies")
  add_dependencies(lcm_processes_test amorph)
  if(TARGET lcm_round_trip)
    amorph_program(_round_trip lcm_round_trip)
    target_compile_definitions(lcm_processes_test PRIVATE
                               AMORPH_EXAMPLE_ROUND_TRIP="${_round_trip}")
    add_dependencies(lcm_processes_test lcm_round_trip)
  endif()
  # amorph replay: logs written in process, and (with amorph sim) a run recorded by lcm-logger
  # and played by lcm-logplayer (Debian's liblcm-bin).
  amorph_test(lcm_replay_test LABEL lcm SOURCES replay_test.cpp LIBS amorph_node)
  target_compile_definitions(lcm_replay_test PRIVATE AMORPH_BINARY="${_amorph}")
  add_dependencies(lcm_replay_test amorph)
  find_program(AMORPH_LCM_LOGGER lcm-logger)
  find_program(AMORPH_LCM_LOGPLAYER lcm-logplayer)
  if(AMORPH_LCM_LOGGER AND AMORPH_LCM_LOGPLAYER)
    target_compile_definitions(lcm_replay_test PRIVATE AMORPH_LCM_LOGGER="${AMORPH_LCM_LOGGER}"
                               AMORPH_LCM_LOGPLAYER="${AMORPH_LCM_LOGPLAYER}")
  endif()
  # The Python and Java message types (schemas/CMakeLists.txt) decode what our C++ encodes.
  amorph_test(lcm_types_test LABEL lcm SOURCES lcm_types_test.cpp LIBS amorph_node)
  target_compile_definitions(lcm_types_test PRIVATE AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Debian's python3 as the other tests use it (a version manager's shim on PATH costs seconds).
  find_program(AMORPH_LCM_TYPES_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(AMORPH_LCM_TYPES_PYTHON3 python3)
  if(AMORPH_LCM_TYPES_PYTHON3 AND TARGET amorph_lcm_python)
    target_compile_definitions(lcm_types_test PRIVATE AMORPH_TEST_PYTHON3="${AMORPH_LCM_TYPES_PYTHON3}"
                               AMORPH_LCM_PYTHON_DIR="${AMORPH_LCM_PYTHON_DIR}")
    add_dependencies(lcm_types_test amorph_lcm_python)
  endif()
  find_program(AMORPH_JAVA java)
  if(AMORPH_JAVA AND TARGET amorph_lcm_java)
    find_file(AMORPH_JCHART2D_JAR jchart2d.jar PATHS /usr/share/java NO_DEFAULT_PATH)
    set(_spy_classpath ${AMORPH_LCM_JAVA_JAR})
    if(AMORPH_JCHART2D_JAR)
      string(APPEND _spy_classpath ":${AMORPH_JCHART2D_JAR}")
    endif()
    target_compile_definitions(lcm_types_test PRIVATE AMORPH_JAVA="${AMORPH_JAVA}"
                               AMORPH_LCM_TYPES_JAR="${AMORPH_LCM_TYPES_JAR}"
                               AMORPH_LCM_JAVA_CLASSPATH="${_spy_classpath}:${AMORPH_LCM_TYPES_JAR}")
    add_dependencies(lcm_types_test amorph_lcm_java)
  endif()
endif()
if(TARGET amorph_bridge)
  target_compile_definitions(lcm_processes_test PRIVATE AMORPH_TEST_SIM=1)
  target_compile_definitions(lcm_replay_test PRIVATE AMORPH_TEST_SIM=1)
  amorph_test(lcm_bridge_test LABEL lcm SOURCES bridge_test.cpp LIBS amorph_bridge)
  # The stepping threads alone, and whole bridge runs, under a counting allocator (each its own
  # executable: the counter replaces the program's allocator).
  amorph_test(lcm_step_pool_test LABEL lcm SOURCES step_pool_test.cpp LIBS amorph_bridge)
  amorph_test(lcm_bridge_no_alloc_test LABEL lcm SOURCES bridge_no_alloc_test.cpp
              LIBS amorph_bridge)
  target_compile_definitions(lcm_bridge_no_alloc_test PRIVATE AMORPH_BINARY="${_amorph}")
  add_dependencies(lcm_bridge_no_alloc_test amorph)
  # A node on one host serving a sim on another: two network namespaces of the test's own,
  # joined by a veth pair, udpm with ttl=1 between them.
  amorph_test(lcm_hosts_test LABEL lcm SOURCES hosts_test.cpp LIBS amorph_node)
  target_compile_definitions(lcm_hosts_test PRIVATE AMORPH_BINARY="${_amorph}"
                             AMORPH_POLICY="${PROJECT_SOURCE_DIR}/policies/walkers_small.amorph")
  add_dependencies(lcm_hosts_test amorph)
endif()

# The RealtimeSanitizer build: the inference step and the bridge's stepping threads under
# [[clang::nonblocking]] enforcement.
if(AMORPH_RTSAN AND TARGET amorph_node)
  amorph_test(lcm_node_realtime_test LABEL realtime SOURCES node_realtime_test.cpp LIBS amorph_node)
endif()
if(AMORPH_RTSAN AND TARGET amorph_bridge)
  amorph_test(lcm_bridge_realtime_test LABEL realtime SOURCES bridge_realtime_test.cpp
              LIBS amorph_bridge)
endif()
