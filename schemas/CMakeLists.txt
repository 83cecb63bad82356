# Generated code for the schemas, written under the build tree.
set(_policy_header ${AMORPH_GENERATED_DIR}/policy_generated.h)
add_custom_command(
  OUTPUT ${_policy_header}
  COMMAND flatbuffers::flatc --cpp --scoped-enums -o ${AMORPH_GENERATED_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/policy.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/policy.fbs
  COMMENT "flatc policy.fbs")
add_custom_target(amorph_policy_schema DEPENDS ${_policy_header})
add_library(amorph_policy_fbs INTERFACE)
add_dependencies(amorph_policy_fbs amorph_policy_schema)
target_include_directories(amorph_policy_fbs INTERFACE ${AMORPH_GENERATED_DIR})
target_link_libraries(amorph_policy_fbs INTERFACE flatbuffers::flatbuffers)
