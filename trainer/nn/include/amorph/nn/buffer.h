// AlignedBuffer: one 64-byte aligned, zero-initialised block of T, the storage behind every
// parameter set, gradient set, optimiser state and workspace in the trainer.
//
// Ownership: the buffer owns its memory; views (raw pointers) into it stay valid until it is
// destroyed or moved from. Cost: allocates once, in the constructor; nothing else allocates.
// Thread safety: none of its own; distinct threads may write disjoint ranges.
#pragma once

#include <cstddef>
#include <cstring>
#include <memory>
#include <new>

namespace amorph::nn {

// Offsets into flat buffers are rounded up to this many bytes, so every tensor starts on a cache
// line (and an AVX-512 vector).
inline constexpr size_t kAlignBytes = 64;

template <typename T>
inline size_t align_count(size_t n) {
  constexpr size_t per_line = kAlignBytes / sizeof(T);
  return (n + per_line - 1) / per_line * per_line;
}

template <typename T>
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  explicit AlignedBuffer(size_t n) : size_(n) {
    if (n > 0) {
      data_.reset(static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(kAlignBytes))));
      zero();
    }
  }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  size_t size() const { return size_; }
  T& operator[](size_t i) { return data_.get()[i]; }
  const T& operator[](size_t i) const { return data_.get()[i]; }
  void zero() {
    if (size_) std::memset(static_cast<void*>(data_.get()), 0, size_ * sizeof(T));
  }

 private:
  struct Free {
    void operator()(T* p) const { ::operator delete(p, std::align_val_t(kAlignBytes)); }
  };
  std::unique_ptr<T, Free> data_;
  size_t size_ = 0;
};

}  // namespace amorph::nn
