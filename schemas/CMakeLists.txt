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

# LCM message types (observation_t, action_t, morphology_t): C++ headers from lcm-gen, included as
# <amorph_lcm/observation_t.hpp> through the interface target amorph_lcm_types.
if(AMORPH_BUILD_LCM)
  set(_lcm_types observation_t action_t morphology_t)
  set(_lcm_out ${AMORPH_GENERATED_DIR}/lcm)
  set(_lcm_sources)
  set(_lcm_headers)
  foreach(t IN LISTS _lcm_types)
    list(APPEND _lcm_sources ${CMAKE_CURRENT_SOURCE_DIR}/${t}.lcm)
    list(APPEND _lcm_headers ${_lcm_out}/amorph_lcm/${t}.hpp)
  endforeach()
  add_custom_command(
    OUTPUT ${_lcm_headers}
    COMMAND ${LCM_GEN} --cpp --cpp-hpath ${_lcm_out} ${_lcm_sources}
    DEPENDS ${_lcm_sources}
    COMMENT "lcm-gen ${_lcm_types}")
  add_custom_target(amorph_lcm_schema DEPENDS ${_lcm_headers})
  add_library(amorph_lcm_types INTERFACE)
  add_dependencies(amorph_lcm_types amorph_lcm_schema)
  target_include_directories(amorph_lcm_types INTERFACE $<BUILD_INTERFACE:${_lcm_out}>
                                                        $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  set_target_properties(amorph_lcm_types PROPERTIES EXPORT_NAME lcm_types)
  target_link_libraries(amorph_lcm_types INTERFACE lcm::lcm)
endif()
