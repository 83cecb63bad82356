// Writing policy files: the one place the flatbuffer is built in C++ (the trainer's export, the
// tests, the tools). tools/torch_to_amorph.py is the Python twin.
//
// Cost: allocates; not real-time safe. Thread-safe (no shared state).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "amorph/policy.h"

namespace amorph {

// A tensor to write: row-major float32 data whose length is the product of `shape`.
struct TensorData {
  std::string name;
  std::vector<uint32_t> shape;
  std::vector<float> data;
};

// The tensor names and shapes a configuration requires, in the canonical order
// (schemas/policy.fbs lists them). Data vectors are empty.
std::vector<TensorData> expected_tensors(const NetworkConfig& config);

// Serialises a policy in the current format: every tensor 64-byte aligned, the CRC-32 over the
// tensors' data in the order given, then the whole-file CRC-32 (stamp_file_crc32). Does not
// validate; Policy::load_buffer on the result does.
std::vector<uint8_t> serialize_policy(const NetworkConfig& config, const PolicyMetadata& metadata,
                                      const std::vector<TensorData>& tensors);

// Recomputes and stores the whole-file CRC-32 of a serialized policy (schemas/policy.fbs,
// Policy.file_crc32), for tools and tests that edit a file's bytes. Returns false when the bytes
// are not a verifiable policy buffer or carry no file_crc32 field.
bool stamp_file_crc32(std::vector<uint8_t>& bytes);

// The CRC-32 of `size` bytes with the four at `skip` (the file_crc32 field) read as zero.
uint32_t file_crc32_skipping(const uint8_t* bytes, size_t size, size_t skip) noexcept;

// Writes serialize_policy's bytes atomically and durably (temporary file, fsync, rename,
// fsync of the directory). Returns false and fills `error` on failure.
bool write_policy_file(const std::string& path, const std::vector<uint8_t>& bytes,
                       std::string* error);

}  // namespace amorph
