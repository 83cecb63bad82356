# The trainer. amorph_nn: layers with forward and backward, the AMORPHEUS actor and critics, Adam,
# and one TD3 iteration (trainer/nn/). Depends on Eigen and amorph_runtime (for the policy writer
# and the Policy type that export/import use); no MuJoCo.

# The trainer runs where it is built, and nearly all of its time is in Eigen's matrix products,
# which are compiled for the instruction set the compiler targets: without -march they use SSE2
# only (about 4x slower than AVX-512 here). The flag is PUBLIC so that every file that includes
# Eigen next to amorph_nn (tests, benchmarks, the TD3 loop) is compiled for the same target:
# mixing Eigen instantiations built for different targets in one program breaks the ODR.
set(AMORPH_TRAINER_MARCH "native" CACHE STRING
    "-march for the trainer (amorph_nn and what links it); empty for the compiler default")

add_library(amorph_nn STATIC
  nn/src/actor_critic.cpp
  nn/src/arch/nervenet_model.cpp
  nn/src/arch/smp_model.cpp
  nn/src/arch/transformer_model.cpp
  nn/src/gemm.cpp
  nn/src/model.cpp
  nn/src/nervenet.cpp
  nn/src/ops.cpp
  nn/src/smp.cpp
  nn/src/optim.cpp
  nn/src/td3_update.cpp
  nn/src/team.cpp
  nn/src/transformer.cpp)
target_include_directories(amorph_nn PUBLIC nn/include)
target_link_libraries(amorph_nn PUBLIC amorph_runtime Eigen3::Eigen)
# Eigen's products take their blocking buffers from the stack (alloca) up to this size and from
# the heap above it; 1 MiB covers every product of the paper networks, so a training step does
# not allocate. Threads have 8 MiB stacks.
target_compile_definitions(amorph_nn PUBLIC EIGEN_STACK_ALLOCATION_LIMIT=1048576
                                            EIGEN_DONT_PARALLELIZE)
# sqrt and exp without errno let the compiler vectorise Adam's and the softmax's loops (PyTorch
# is built so too), and 512-bit vectors for those loops (GCC prefers 256 for this CPU). Private:
# they change no interface.
target_compile_options(amorph_nn PRIVATE -fno-math-errno -mprefer-vector-width=512)
if(AMORPH_TRAINER_MARCH)
  target_compile_options(amorph_nn PUBLIC -march=${AMORPH_TRAINER_MARCH})
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports Eigen's AVX-512 reductions (_mm256_undefined_pd) as maybe-uninitialized: a
  # known false positive, in every file that includes Eigen with AVX-512 on.
  target_compile_options(amorph_nn PUBLIC -Wno-maybe-uninitialized)
endif()
find_package(Threads REQUIRED)
target_link_libraries(amorph_nn PUBLIC Threads::Threads)

# trainer/td3: amorph_trainer, the TD3 loop over many morphologies: replay buffers, the round and
# update schedule, checkpoints, metrics and the learning-curve picture, evaluation through the
# runtime (`amorph train`, `amorph eval`), the attention analysis's statistics and pictures
# (`amorph attention`). Depends on amorph_nn and amorph_sim.
add_library(amorph_trainer STATIC
  td3/src/attention.cpp
  td3/src/attention_report.cpp
  td3/src/binary_io.cpp
  td3/src/evaluate.cpp
  td3/src/experiment.cpp
  td3/src/experiment_summary.cpp
  td3/src/metrics.cpp
  td3/src/replay_buffer.cpp
  td3/src/run.cpp
  td3/src/svg_plot.cpp
  td3/src/train_config.cpp
  td3/src/trainer.cpp)
target_include_directories(amorph_trainer PUBLIC td3/include)
target_link_libraries(amorph_trainer PUBLIC amorph_nn amorph_sim)

# trainer/mpi: amorph_mpi, the MPI world as the learner's nn::Collective (amorph/mpi/world.h), so
# that `mpirun -n K amorph train` splits each TD3 iteration over K processes (docs/scale.md). Only
# this library includes mpi.h; everything else sees the abstract Collective.
add_library(amorph_mpi_launcher INTERFACE)  # launcher.h: header-only, no MPI
target_include_directories(amorph_mpi_launcher INTERFACE mpi/include)
if(NOT AMORPH_WITH_MPI STREQUAL "OFF")
  # The C API through the C++ compiler; the deprecated C++ bindings (libmpi_cxx) are not used.
  set(MPI_CXX_SKIP_MPICXX ON)
  if(AMORPH_WITH_MPI STREQUAL "ON")
    find_package(MPI REQUIRED COMPONENTS CXX)
  else()
    find_package(MPI QUIET COMPONENTS CXX)
  endif()
  if(MPI_CXX_FOUND)
    add_library(amorph_mpi STATIC mpi/src/world.cpp)
    target_include_directories(amorph_mpi PUBLIC mpi/include)
    target_link_libraries(amorph_mpi PUBLIC amorph_nn amorph_mpi_launcher PRIVATE MPI::MPI_CXX)
    message(STATUS "amorph: training over MPI (MPI ${MPI_CXX_VERSION})")
  else()
    message(STATUS "amorph: no MPI found; training runs in one process (AMORPH_WITH_MPI=ON requires it)")
  endif()
endif()
