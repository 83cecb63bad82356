#include "amorph/mpi/world.h"

#include <mpi.h>

#include <algorithm>
#include <climits>
#include <cstdio>
#include <vector>

namespace amorph::mpi {

namespace {

class MpiWorld final : public nn::Collective {
 public:
  MpiWorld() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    counts_.resize(size_);
    displs_.resize(size_);
  }
  ~MpiWorld() override { MPI_Finalize(); }

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void allgather_blocks(void* data, const size_t* offsets) override {
    // MPI counts and displacements are ints: up to 2 GiB in all it is one MPI_Allgatherv
    // (the paper networks send tens of MiB); beyond, each rank's block is broadcast in pieces.
    if (offsets[size_] <= static_cast<size_t>(INT_MAX)) {
      for (int r = 0; r < size_; ++r) {
        counts_[r] = static_cast<int>(offsets[r + 1] - offsets[r]);
        displs_[r] = static_cast<int>(offsets[r]);
      }
      MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data, counts_.data(), displs_.data(),
                     MPI_BYTE, MPI_COMM_WORLD);
      return;
    }
    for (int r = 0; r < size_; ++r)
      broadcast(static_cast<char*>(data) + offsets[r], offsets[r + 1] - offsets[r], r);
  }

  int max(int value) override {
    int result = value;
    MPI_Allreduce(&value, &result, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    return result;
  }

  void exchange(const Transfer* sends, int send_count, const Transfer* receives,
                int receive_count) override {
    const size_t n = static_cast<size_t>(send_count) + receive_count;
    if (requests_.size() < n) requests_.resize(n);
    int k = 0;
    // Receives first, so that every message has a buffer waiting.
    for (int i = 0; i < receive_count; ++i)
      MPI_Irecv(receives[i].data, checked_count(receives[i].bytes), MPI_BYTE, receives[i].peer,
                receives[i].tag, MPI_COMM_WORLD, &requests_[k++]);
    for (int i = 0; i < send_count; ++i)
      MPI_Isend(sends[i].data, checked_count(sends[i].bytes), MPI_BYTE, sends[i].peer,
                sends[i].tag, MPI_COMM_WORLD, &requests_[k++]);
    MPI_Waitall(k, requests_.data(), MPI_STATUSES_IGNORE);
  }

  void broadcast(void* data, size_t bytes, int root) override {
    constexpr size_t kMaxCall = size_t{1} << 30;  // bytes per MPI_Bcast (its count is an int)
    for (size_t at = 0; at < bytes; at += kMaxCall)
      MPI_Bcast(static_cast<char*>(data) + at, static_cast<int>(std::min(kMaxCall, bytes - at)),
                MPI_BYTE, root, MPI_COMM_WORLD);
  }

 private:
  // One message is at most INT_MAX bytes (MPI's count); the learner's are a few MiB.
  static int checked_count(size_t bytes) {
    if (bytes > static_cast<size_t>(INT_MAX)) {
      std::fprintf(stderr, "amorph: one MPI message of %zu bytes is over MPI's limit\n", bytes);
      MPI_Abort(MPI_COMM_WORLD, 1);
    }
    return static_cast<int>(bytes);
  }

  int rank_ = 0, size_ = 1;
  std::vector<int> counts_, displs_;  // sized once: the collectives allocate nothing
  std::vector<MPI_Request> requests_;
};

}  // namespace

std::unique_ptr<nn::Collective> join_launched_world(std::string* error) {
  if (!launched_by_mpi()) return nullptr;
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized) {
    *error = "MPI was already initialised in this process";
    return nullptr;
  }
  int provided = 0;
  if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
    *error = "MPI_Init_thread failed";
    return nullptr;
  }
  if (provided < MPI_THREAD_FUNNELED) {
    MPI_Finalize();
    *error = "this MPI library does not support threads (MPI_THREAD_FUNNELED)";
    return nullptr;
  }
  return std::make_unique<MpiWorld>();
}

}  // namespace amorph::mpi
