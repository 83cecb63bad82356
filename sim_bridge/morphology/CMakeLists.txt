# The morphology suites: parametric families that generate MJCF, named variants, suites and task
# rules (include/amorph/sim/morphology.h). No MuJoCo dependency: the env compiles what this writes.
add_library(amorph_morphology STATIC src/morphology.cpp src/families.cpp src/model_spec.cpp
            src/body_tree.cpp src/mjcf_file.cpp)
target_include_directories(amorph_morphology PUBLIC include)
set_target_properties(amorph_morphology PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(amorph_morphology PRIVATE -Werror=switch)  # a family without a definition
target_link_libraries(amorph_morphology PRIVATE amorph_runtime)  # amorph/bounded_file.h
