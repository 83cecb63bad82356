// The MPI world as an nn::Collective (amorph/nn/collective.h): how `amorph train` and
// `amorph experiment` run as one group of processes under mpirun or srun (docs/scale.md).
//
// amorph_mpi is built only when the build has MPI (AMORPH_WITH_MPI, Debian's Open MPI); nothing
// below it (amorph_nn, amorph_trainer, the runtime) includes MPI.
// launched_by_mpi() (launcher.h) tells whether there is a world to join.
// Lifetime: join_launched_world() initialises MPI once per process (MPI_THREAD_FUNNELED: only the
// thread that joined calls MPI) and the returned object finalises it when destroyed; MPI cannot
// be initialised again after that. Thread safety: as nn::Collective.
#pragma once

#include <memory>
#include <string>

#include "amorph/mpi/launcher.h"
#include "amorph/nn/collective.h"

namespace amorph::mpi {

// The world of the processes the launcher started. Null when not launched_by_mpi(); also null,
// with *error saying why, when MPI refuses to start (e.g. no thread support).
std::unique_ptr<nn::Collective> join_launched_world(std::string* error);

}  // namespace amorph::mpi
