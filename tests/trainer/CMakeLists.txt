# Trainer tests (ctest -L trainer). Gradient checks run in double precision on small shapes; the
# paper-sized networks appear only where a comparison needs them (runtime and PyTorch parity).
amorph_test(trainer_ops_test LABEL trainer SOURCES ops_test.cpp LIBS amorph_nn)
amorph_test(trainer_transformer_test LABEL trainer SOURCES transformer_test.cpp LIBS amorph_nn)
amorph_test(trainer_export_test LABEL trainer SOURCES export_test.cpp LIBS amorph_nn)
# Runs tests/trainer/torch_reference.py with /usr/bin/python3 (python3-torch).
amorph_test(trainer_torch_parity_test LABEL trainer SOURCES torch_parity_test.cpp LIBS amorph_nn)
target_compile_definitions(trainer_torch_parity_test PRIVATE AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
amorph_test(trainer_optim_test LABEL trainer SOURCES optim_test.cpp LIBS amorph_nn)
amorph_test(trainer_td3_update_test LABEL trainer SOURCES td3_update_test.cpp LIBS amorph_nn)
amorph_test(trainer_no_alloc_test LABEL trainer SOURCES no_alloc_test.cpp LIBS amorph_nn)
