// Whether an MPI launcher (mpirun/mpiexec, srun with PMI or PMIx) started this process: the
// launchers' environment variables. Header-only and MPI-free, so that a build without MPI can
// still tell a user who ran it under mpirun that every rank would train alone.
// Cost: a few getenv calls. Thread safety: as getenv.
#pragma once

#include <cstdlib>

namespace amorph::mpi {

// Open MPI's mpirun (OMPI_COMM_WORLD_*), PMIx (Open MPI 4+, srun --mpi=pmix) and PMI-1/2
// (MPICH's hydra, srun --mpi=pmi2): prefixes of the variables a launcher sets, null-terminated
// (a program whose children must not join its job unsets them there).
inline constexpr const char* kLauncherEnvironmentPrefixes[] = {"OMPI_", "PMIX_", "PMI_", nullptr};

// True when the variables that name a process's place in a job are set.
inline bool launched_by_mpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE"})
    if (std::getenv(name)) return true;
  return false;
}

}  // namespace amorph::mpi
