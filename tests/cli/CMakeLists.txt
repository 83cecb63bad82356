amorph_test(cli_test LABEL cli SOURCES cli_test.cpp LIBS amorph_runtime)
target_compile_definitions(cli_test PRIVATE AMORPH_BINARY="$<TARGET_FILE:amorph>")
add_dependencies(cli_test amorph)
