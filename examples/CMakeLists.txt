# Tiny programs, one concept each: the way in for a newcomer after the README.
add_executable(policy_step policy_step.cpp)
target_link_libraries(policy_step PRIVATE amorph_runtime)
