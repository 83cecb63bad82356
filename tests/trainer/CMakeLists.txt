# Trainer tests (ctest -L trainer). Gradient checks run in double precision on small shapes; the
# paper-sized networks appear only where a comparison needs them (runtime and PyTorch parity).
amorph_test(trainer_ops_test LABEL trainer SOURCES ops_test.cpp LIBS amorph_nn)
amorph_test(trainer_gemm_test LABEL trainer SOURCES gemm_test.cpp LIBS amorph_nn)
amorph_test(trainer_transformer_test LABEL trainer SOURCES transformer_test.cpp LIBS amorph_nn)
amorph_test(trainer_smp_model_test LABEL trainer SOURCES smp_model_test.cpp LIBS amorph_nn)
amorph_test(trainer_nervenet_model_test LABEL trainer SOURCES nervenet_model_test.cpp LIBS amorph_nn)
amorph_test(trainer_export_test LABEL trainer SOURCES export_test.cpp LIBS amorph_nn)
# Runs tests/trainer/torch_reference.py with /usr/bin/python3 (python3-torch).
amorph_test(trainer_torch_parity_test LABEL trainer SOURCES torch_parity_test.cpp LIBS amorph_nn)
target_compile_definitions(trainer_torch_parity_test PRIVATE AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The same for SMP: tests/trainer/torch_reference_smp.py (tools/python/smp_torch.py's modules).
amorph_test(trainer_torch_parity_smp_test LABEL trainer SOURCES torch_parity_smp_test.cpp
            LIBS amorph_nn)
target_compile_definitions(trainer_torch_parity_smp_test PRIVATE
                           AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The same for NerveNet: tests/trainer/torch_reference_nervenet.py
# (tools/python/nervenet_torch.py's NerveNet).
amorph_test(trainer_torch_parity_nervenet_test LABEL trainer
            SOURCES torch_parity_nervenet_test.cpp LIBS amorph_nn)
target_compile_definitions(trainer_torch_parity_nervenet_test PRIVATE
                           AMORPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
amorph_test(trainer_optim_test LABEL trainer SOURCES optim_test.cpp LIBS amorph_nn)
amorph_test(trainer_td3_update_test LABEL trainer SOURCES td3_update_test.cpp LIBS amorph_nn)
amorph_test(trainer_no_alloc_test LABEL trainer SOURCES no_alloc_test.cpp LIBS amorph_nn)

# trainer/td3: the TD3 loop over many morphologies (replay buffers, the round and update
# schedule, checkpoints and resume, metrics and the curve, the CLI, a seeded learning run).
if(TARGET amorph_trainer)
  amorph_test(trainer_td3_replay_buffer_test LABEL trainer SOURCES td3_replay_buffer_test.cpp
              LIBS amorph_trainer)
  amorph_test(trainer_td3_schedule_test LABEL trainer SOURCES td3_schedule_test.cpp
              LIBS amorph_trainer)
  amorph_test(trainer_td3_checkpoint_test LABEL trainer SOURCES td3_checkpoint_test.cpp
              LIBS amorph_trainer)
  amorph_test(trainer_td3_metrics_test LABEL trainer SOURCES td3_metrics_test.cpp
              LIBS amorph_trainer)
  amorph_test(trainer_td3_cli_test LABEL trainer SOURCES td3_cli_test.cpp LIBS amorph_trainer)
  target_compile_definitions(trainer_td3_cli_test PRIVATE AMORPH_BINARY="$<TARGET_FILE:amorph>")
  add_dependencies(trainer_td3_cli_test amorph)
  amorph_test(trainer_td3_learning_test LABEL trainer SOURCES td3_learning_test.cpp
              LIBS amorph_trainer)
  amorph_test(trainer_td3_config_test LABEL trainer SOURCES td3_config_test.cpp LIBS amorph_trainer)
  # The attention analysis (attention.h, attention_report.h) on hand-computed masks and a real
  # rollout, and `amorph attention` through the binary on the shipped policies.
  amorph_test(trainer_td3_attention_test LABEL trainer SOURCES td3_attention_test.cpp
              LIBS amorph_trainer)
  target_compile_definitions(trainer_td3_attention_test PRIVATE
                             AMORPH_WALKER_POLICY="${PROJECT_SOURCE_DIR}/policies/walkers_small.amorph")
  amorph_test(trainer_td3_attention_cli_test LABEL trainer SOURCES td3_attention_cli_test.cpp
              LIBS amorph_trainer)
  target_compile_definitions(trainer_td3_attention_cli_test PRIVATE
      AMORPH_BINARY="$<TARGET_FILE:amorph>"
      AMORPH_WALKER_POLICY="${PROJECT_SOURCE_DIR}/policies/walkers_small.amorph"
      AMORPH_SMP_WALKER_POLICY="${PROJECT_SOURCE_DIR}/policies/walkers_smp_small.amorph"
      AMORPH_NERVENET_WALKER_POLICY="${PROJECT_SOURCE_DIR}/policies/walkers_nervenet_small.amorph")
  add_dependencies(trainer_td3_attention_cli_test amorph)
endif()

# `mpirun -n 2 amorph train` against one process (trainer/mpi, docs/scale.md): built with MPI.
if(TARGET amorph_mpi AND MPIEXEC_EXECUTABLE)
  amorph_test(trainer_mpi_test LABEL trainer SOURCES mpi_test.cpp LIBS amorph_trainer)
  target_compile_definitions(trainer_mpi_test PRIVATE AMORPH_BINARY="$<TARGET_FILE:amorph>"
                                                      MPIRUN_BINARY="${MPIEXEC_EXECUTABLE}")
  add_dependencies(trainer_mpi_test amorph)
endif()

# `amorph experiment` (grids of train runs, their summary) through the binary; with MPI also
# under `mpirun -n 2`.
if(TARGET amorph_trainer)
  amorph_test(trainer_td3_experiment_test LABEL trainer SOURCES td3_experiment_test.cpp
              LIBS amorph_trainer)
  target_compile_definitions(trainer_td3_experiment_test PRIVATE
                             AMORPH_BINARY="$<TARGET_FILE:amorph>")
  add_dependencies(trainer_td3_experiment_test amorph)
  if(TARGET amorph_mpi AND MPIEXEC_EXECUTABLE)
    target_compile_definitions(trainer_td3_experiment_test PRIVATE
                               MPIRUN_BINARY="${MPIEXEC_EXECUTABLE}")
  endif()
endif()
