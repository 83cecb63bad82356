# Trainer tests (ctest -L trainer). Gradient checks run in double precision on small shapes; the
# paper-sized networks appear only where a comparison needs them (runtime and PyTorch parity).
amorph_test(trainer_ops_test LABEL trainer SOURCES ops_test.cpp LIBS amorph_nn)
amorph_test(trainer_transformer_test LABEL trainer SOURCES transformer_test.cpp LIBS amorph_nn)
