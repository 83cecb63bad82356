// Collective: the group of processes that train one set of networks together (MPI ranks, one
// per process; docs/scale.md). The learner and the trainer talk to the group only through this
// interface, so amorph_nn and amorph_trainer know nothing of MPI; amorph_mpi (trainer/mpi/)
// implements it on MPI, and a null Collective* everywhere means one process, as without mpirun.
//
// Every call is collective: every rank of the group makes the same calls in the same order,
// with the same sizes, or the group hangs (MPI's rule). The callers keep that invariant by
// running the same deterministic program on identical state.
// Cost: each call blocks until the group has met (exchange: until its own transfers are done);
// none allocates, except that exchange() grows its request list the first time it needs more.
// Thread safety: called from one thread per process (the one that created it; MPI's
// THREAD_FUNNELED). Errors: a failed transfer aborts the whole group (MPI_ERRORS_ARE_FATAL):
// there is no state to recover from a half-done collective.
#pragma once

#include <cstddef>

namespace amorph::nn {

class Collective {
 public:
  virtual ~Collective() = default;
  virtual int rank() const = 0;  // 0 .. size() - 1
  virtual int size() const = 0;  // >= 1

  // In place, over `data` split into size() consecutive blocks: rank r's block is the bytes
  // [offsets[r], offsets[r + 1]); on return every rank's `data` holds every rank's block.
  // offsets has size() + 1 entries, the same on every rank.
  virtual void allgather_blocks(void* data, const size_t* offsets) = 0;
  // The largest `value` over the ranks, on every rank (e.g. "some rank was told to stop").
  virtual int max(int value) = 0;
  // `bytes` bytes of `data` from rank `root` to every rank.
  virtual void broadcast(void* data, size_t bytes, int root) = 0;

  // Point to point, all at once: every send goes to its peer, where a receive of the same
  // bytes and tag (0..32767) names this rank; returns when all of them are done. The lists may
  // be empty on some ranks. Buffers must not overlap.
  struct Transfer {
    int peer;
    void* data;
    size_t bytes;
    int tag;
  };
  virtual void exchange(const Transfer* sends, int send_count, const Transfer* receives,
                        int receive_count) = 0;
};

}  // namespace amorph::nn
