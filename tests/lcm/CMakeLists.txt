# LCM: the message checks, the policy node (in process on memq://, and `amorph serve` as a
# process), the sim bridge and `amorph sim`. Tests that use udpm enter a network namespace of
# their own first (netns.h): their traffic never leaves it.
if(TARGET amorph_node)
  amorph_test(lcm_messages_test LABEL lcm SOURCES messages_test.cpp LIBS amorph_node)
endif()
if(TARGET amorph_node)
  amorph_test(lcm_node_test LABEL lcm SOURCES node_test.cpp LIBS amorph_node)
endif()
if(TARGET amorph_node)
  amorph_test(lcm_node_no_alloc_test LABEL lcm SOURCES node_no_alloc_test.cpp LIBS amorph_node)
endif()
if(TARGET amorph_node AND TARGET amorph)
  amorph_test(lcm_serve_process_test LABEL lcm SOURCES serve_process_test.cpp LIBS amorph_node)
  target_compile_definitions(lcm_serve_process_test PRIVATE AMORPH_BINARY="$<TARGET_FILE:amorph>")
  add_dependencies(lcm_serve_process_test amorph)
endif()
