// Binary files for checkpoints: a writer that streams to a temporary file with a running CRC-32
// and publishes it atomically, and a reader with bounds checks. Private to amorph_trainer.
//
// File layout: a 32-byte header, then the payload.
//   [0, 8)   magic
//   [8, 12)  u32 format version
//   [12, 16) u32 0x01020304 (byte order: the file is read back on the machine kind that wrote it)
//   [16, 24) u64 payload bytes
//   [24, 28) u32 CRC-32 of the payload (amorph::crc32, zlib's)
//   [28, 32) u32 0
// Values are native little-endian; strings and arrays carry a u64 length first.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

namespace amorph::trainer::io {

inline constexpr size_t kHeaderBytes = 32;

// Removes, from `dir`, the temporary files `<name>.tmp.<pid>` that a writer killed before it
// committed left behind (checkpoints, the policy files, the CSVs: every file of a run is written
// this way), for each <name> that `is_run_file` accepts and whose process <pid> is gone.
// Returns how many it removed. Allocates; not real-time safe.
int remove_stale_temporaries(const std::string& dir,
                             const std::function<bool(const std::string& name)>& is_run_file);

class FileWriter {
 public:
  // Opens `path`.tmp.<pid> for writing; check ok().
  FileWriter(const std::string& path, const char magic[8], uint32_t version);
  ~FileWriter();  // removes the temporary file unless commit() succeeded
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }

  void bytes(const void* data, size_t n);
  void u32(uint32_t v) { bytes(&v, sizeof v); }
  void i32(int32_t v) { bytes(&v, sizeof v); }
  void u64(uint64_t v) { bytes(&v, sizeof v); }
  void i64(int64_t v) { bytes(&v, sizeof v); }
  void f64(double v) { bytes(&v, sizeof v); }
  void str(const std::string& s) {
    u64(s.size());
    bytes(s.data(), s.size());
  }
  void floats(const float* p, size_t n) {
    u64(n);
    bytes(p, n * sizeof(float));
  }

  // Writes the header, fsyncs, renames over `path` and fsyncs the directory. False and error()
  // on failure (the temporary file is removed; `path` is untouched).
  bool commit();

 private:
  void fail(const std::string& what);
  std::string path_, tmp_;
  FILE* f_ = nullptr;
  char magic_[8];
  uint32_t version_;
  uint64_t payload_ = 0;
  uint32_t crc_ = 0;
  bool ok_ = true, committed_ = false;
  std::string error_;
};

// Reads a whole file written by FileWriter, checking magic, version, size and CRC first.
class FileReader {
 public:
  // After construction check ok(); error() names the problem: missing file, wrong magic,
  // unsupported version, truncated or oversized, checksum mismatch.
  FileReader(const std::string& path, const char magic[8], uint32_t version);
  ~FileReader();
  bool ok() const { return ok_; }
  bool missing() const { return missing_; }  // the file does not exist
  const std::string& error() const { return error_; }
  uint64_t payload_bytes() const { return payload_; }
  uint64_t remaining() const { return payload_ - read_; }

  // Each read fails (sets !ok(), returns zeros) when it would run past the payload.
  bool bytes(void* out, size_t n);
  uint32_t u32();
  int32_t i32();
  uint64_t u64();
  int64_t i64();
  double f64();
  std::string str(size_t max_len = 1 << 20);
  // Reads an array whose length must be `expected` floats.
  bool floats(float* out, size_t expected, const char* what);
  void fail(const std::string& what);

 private:
  FILE* f_ = nullptr;
  uint64_t payload_ = 0, read_ = 0;
  bool ok_ = true, missing_ = false;
  std::string error_;
};

// Writes `bytes` to `path` durably and atomically: a temporary file beside it, fsync, rename,
// fsync of the directory. False and *error on failure (`path` is untouched).
bool write_file_atomic(const std::string& path, const void* bytes, size_t n, std::string* error);

}  // namespace amorph::trainer::io
