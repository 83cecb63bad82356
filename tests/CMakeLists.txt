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

add_subdirectory(runtime)
foreach(part IN ITEMS sim_bridge trainer cli lcm tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
