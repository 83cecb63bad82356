# The `amorph` command-line program.
configure_file(version.h.in ${AMORPH_GENERATED_DIR}/version.h @ONLY)
add_library(amorph_cli_args STATIC args.cpp)
target_include_directories(amorph_cli_args PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(amorph main.cpp cmd_inspect.cpp cmd_act.cpp cmd_bench.cpp tokens_text.cpp)
target_include_directories(amorph PRIVATE ${AMORPH_GENERATED_DIR})
target_link_libraries(amorph PRIVATE amorph_runtime amorph_cli_args)
