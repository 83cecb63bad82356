#include "binary_io.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "amorph/policy.h"

namespace amorph::trainer::io {

int remove_stale_temporaries(const std::string& dir,
                             const std::function<bool(const std::string& name)>& is_run_file) {
  static const std::string kMarker = ".tmp.";
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string file = entry.path().filename().string();
    const size_t marker = file.rfind(kMarker);
    if (marker == std::string::npos || marker == 0 || !is_run_file(file.substr(0, marker)))
      continue;
    const std::string pid_text = file.substr(marker + kMarker.size());
    if (pid_text.empty() || pid_text.find_first_not_of("0123456789") != std::string::npos)
      continue;
    const long pid = std::strtol(pid_text.c_str(), nullptr, 10);
    if (pid == ::getpid()) continue;  // ours, in use
    const bool alive = pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM);
    if (alive) continue;  // another live writer's
    if (std::filesystem::remove(entry.path(), ec)) ++removed;
  }
  return removed;
}

namespace {

constexpr uint32_t kByteOrder = 0x01020304u;

std::string dir_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
}

}  // namespace

FileWriter::FileWriter(const std::string& path, const char magic[8], uint32_t version)
    : path_(path), tmp_(path + ".tmp." + std::to_string(::getpid())), version_(version) {
  std::memcpy(magic_, magic, 8);
  f_ = std::fopen(tmp_.c_str(), "wb");
  if (!f_) {
    fail("cannot create " + tmp_ + ": " + std::strerror(errno));
    return;
  }
  const char zeros[kHeaderBytes] = {};
  if (std::fwrite(zeros, 1, kHeaderBytes, f_) != kHeaderBytes)
    fail("cannot write " + tmp_ + ": " + std::strerror(errno));
}

FileWriter::~FileWriter() {
  if (f_) std::fclose(f_);
  if (!committed_) std::remove(tmp_.c_str());
}

void FileWriter::fail(const std::string& what) {
  if (ok_) error_ = what;
  ok_ = false;
}

void FileWriter::bytes(const void* data, size_t n) {
  if (!ok_ || n == 0) return;
  if (std::fwrite(data, 1, n, f_) != n) {
    fail("cannot write " + tmp_ + ": " + std::strerror(errno));
    return;
  }
  crc_ = crc32(data, n, crc_);
  payload_ += n;
}

namespace {

// fsync the directory holding path, so that a rename into it survives a crash.
void sync_directory(const std::string& path) {
  const int dir = ::open(dir_of(path).c_str(), O_RDONLY | O_DIRECTORY);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

}  // namespace

bool write_file_atomic(const std::string& path, const void* bytes, size_t n, std::string* error) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) {
    *error = "cannot create " + tmp + ": " + std::strerror(errno);
    return false;
  }
  const bool written = (n == 0 || std::fwrite(bytes, 1, n, f) == n) && std::fflush(f) == 0 &&
                       ::fsync(::fileno(f)) == 0;
  const int saved = errno;
  std::fclose(f);
  if (!written || std::rename(tmp.c_str(), path.c_str()) != 0) {
    *error = "cannot write " + path + ": " + std::strerror(written ? errno : saved);
    std::remove(tmp.c_str());
    return false;
  }
  sync_directory(path);
  return true;
}

bool FileWriter::commit() {
  if (!ok_) return false;
  unsigned char header[kHeaderBytes] = {};
  std::memcpy(header, magic_, 8);
  std::memcpy(header + 8, &version_, 4);
  std::memcpy(header + 12, &kByteOrder, 4);
  std::memcpy(header + 16, &payload_, 8);
  std::memcpy(header + 24, &crc_, 4);
  if (std::fseek(f_, 0, SEEK_SET) != 0 || std::fwrite(header, 1, kHeaderBytes, f_) != kHeaderBytes ||
      std::fflush(f_) != 0 || ::fsync(::fileno(f_)) != 0) {
    fail("cannot finish " + tmp_ + ": " + std::strerror(errno));
    return false;
  }
  std::fclose(f_);
  f_ = nullptr;
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    fail("cannot rename " + tmp_ + " to " + path_ + ": " + std::strerror(errno));
    return false;
  }
  committed_ = true;
  sync_directory(path_);  // the rename is durable once the directory entry is on disk
  return true;
}

FileReader::FileReader(const std::string& path, const char magic[8], uint32_t version) {
  f_ = std::fopen(path.c_str(), "rb");
  if (!f_) {
    missing_ = errno == ENOENT;
    fail("cannot open " + path + ": " + std::strerror(errno));
    return;
  }
  struct stat st {};
  if (::fstat(::fileno(f_), &st) != 0) {
    fail("cannot stat " + path + ": " + std::strerror(errno));
    return;
  }
  unsigned char header[kHeaderBytes];
  if (static_cast<uint64_t>(st.st_size) < kHeaderBytes ||
      std::fread(header, 1, kHeaderBytes, f_) != kHeaderBytes) {
    fail(path + " is truncated: " + std::to_string(st.st_size) + " bytes, shorter than the " +
         std::to_string(kHeaderBytes) + "-byte header");
    return;
  }
  if (std::memcmp(header, magic, 8) != 0) {
    fail(path + " is not an amorph checkpoint (wrong magic bytes)");
    return;
  }
  uint32_t file_version, order, crc;
  std::memcpy(&file_version, header + 8, 4);
  std::memcpy(&order, header + 12, 4);
  std::memcpy(&payload_, header + 16, 8);
  std::memcpy(&crc, header + 24, 4);
  if (order != kByteOrder) {
    fail(path + " was written on a machine of the other byte order");
    return;
  }
  if (file_version != version) {
    fail(path + " has checkpoint format version " + std::to_string(file_version) +
         "; this program reads version " + std::to_string(version));
    return;
  }
  const uint64_t actual = static_cast<uint64_t>(st.st_size) - kHeaderBytes;
  if (actual != payload_) {
    fail(path + (actual < payload_ ? " is truncated" : " has trailing bytes") + ": the header " +
         "announces " + std::to_string(payload_) + " payload bytes, the file holds " +
         std::to_string(actual));
    return;
  }
  // Check the CRC before parsing, so corruption is reported as such, not as a strange value.
  std::vector<unsigned char> chunk(1 << 20);
  uint32_t running = 0;
  for (uint64_t left = payload_; left > 0;) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(left, chunk.size()));
    if (std::fread(chunk.data(), 1, n, f_) != n) {
      fail("cannot read " + path + ": " + std::strerror(errno));
      return;
    }
    running = crc32(chunk.data(), n, running);
    left -= n;
  }
  if (running != crc) {
    fail(path + " is corrupted: its checksum does not match its contents");
    return;
  }
  if (std::fseek(f_, kHeaderBytes, SEEK_SET) != 0) fail("cannot seek in " + path);
}

FileReader::~FileReader() {
  if (f_) std::fclose(f_);
}

void FileReader::fail(const std::string& what) {
  if (ok_) error_ = what;
  ok_ = false;
}

bool FileReader::bytes(void* out, size_t n) {
  if (!ok_ || n > remaining()) {
    if (ok_) fail("the checkpoint ends early (a field runs past its end)");
    std::memset(out, 0, n);
    return false;
  }
  if (n && std::fread(out, 1, n, f_) != n) {
    fail(std::string("read error: ") + std::strerror(errno));
    std::memset(out, 0, n);
    return false;
  }
  read_ += n;
  return true;
}

uint32_t FileReader::u32() {
  uint32_t v;
  bytes(&v, sizeof v);
  return v;
}
int32_t FileReader::i32() {
  int32_t v;
  bytes(&v, sizeof v);
  return v;
}
uint64_t FileReader::u64() {
  uint64_t v;
  bytes(&v, sizeof v);
  return v;
}
int64_t FileReader::i64() {
  int64_t v;
  bytes(&v, sizeof v);
  return v;
}
double FileReader::f64() {
  double v;
  bytes(&v, sizeof v);
  return v;
}

std::string FileReader::str(size_t max_len) {
  const uint64_t n = u64();
  if (!ok_) return "";
  if (n > max_len || n > remaining()) {
    fail("a string of " + std::to_string(n) + " bytes does not fit the checkpoint");
    return "";
  }
  std::string s(n, '\0');
  bytes(s.data(), n);
  return s;
}

bool FileReader::floats(float* out, size_t expected, const char* what) {
  const uint64_t n = u64();
  if (!ok_) return false;
  if (n != expected) {
    fail(std::string(what) + " holds " + std::to_string(n) + " values, expected " +
         std::to_string(expected));
    return false;
  }
  return bytes(out, n * sizeof(float));
}

}  // namespace amorph::trainer::io
