# Tests mirror the source tree: tests/<part>/<file>_test.cpp. tests/README.md says how to run a
# subset.
include(GoogleTest)

# amorph_test(NAME LABEL part SOURCES ... LIBS ...): one gtest executable; its tests carry the
# ctest label of the part (ctest -L runtime).
function(amorph_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS "${T_LABEL}")
endfunction()

# A part's tests are added only when that part is built (the RealtimeSanitizer build has the
# runtime alone, a robot's build no MuJoCo).
add_subdirectory(runtime)
add_subdirectory(cli)
add_subdirectory(tools)
if(TARGET amorph_morphology)
  add_subdirectory(sim_bridge)
endif()
if(TARGET amorph_nn)
  add_subdirectory(trainer)
endif()
if(TARGET amorph_node)
  add_subdirectory(lcm)
endif()
