amorph_test(tools_torch_converter_test LABEL tools SOURCES torch_converter_test.cpp LIBS amorph_runtime)
target_compile_definitions(tools_torch_converter_test PRIVATE AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           AMORPH_BINARY="$<TARGET_FILE:amorph>")
add_dependencies(tools_torch_converter_test amorph)

# tools/saturation.py against policies built to be saturated or not (needs the CLI's rollout,
# hence MuJoCo, and python3-torch; run on the build machine only).
if(TARGET amorph_morphology AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME Tools.SaturationCountsActionsAtTheBound
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/saturation_test.py
                   $<TARGET_FILE:amorph> ${PROJECT_SOURCE_DIR})
  set_tests_properties(Tools.SaturationCountsActionsAtTheBound PROPERTIES LABELS tools
                       TIMEOUT 300)
endif()
