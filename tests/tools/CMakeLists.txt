amorph_test(tools_torch_converter_test LABEL tools SOURCES torch_converter_test.cpp LIBS amorph_runtime)
target_compile_definitions(tools_torch_converter_test PRIVATE AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           AMORPH_BINARY="$<TARGET_FILE:amorph>")
add_dependencies(tools_torch_converter_test amorph)
