# sim_bridge: the morphology suites, the MuJoCo environment, and the LCM bridge. Each subfolder is
# one part with its own CMakeLists.txt.
foreach(part IN ITEMS morphology env bridge)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
