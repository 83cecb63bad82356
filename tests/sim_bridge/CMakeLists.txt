# sim_bridge tests; each block is added by the part it tests.
