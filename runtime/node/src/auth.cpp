#include "amorph/node/auth.h"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>

#include "amorph/bounded_file.h"
#include "amorph/printable.h"

namespace amorph::node {
namespace {

static_assert(kMacBytes == crypto_auth_BYTES && kKeyBytes == crypto_auth_KEYBYTES);

// sodium_init() once: it picks the fastest implementations and seeds the random generator.
bool sodium_ready() {
  static const bool ready = sodium_init() >= 0;
  return ready;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

MessageKey::~MessageKey() { sodium_memzero(key_, sizeof key_); }

KeyResult MessageKey::from_bytes(const uint8_t (&bytes)[kKeyBytes]) {
  KeyResult r;
  if (!sodium_ready()) {
    r.error = "libsodium did not initialise";
    return r;
  }
  std::shared_ptr<MessageKey> key(new MessageKey());
  std::memcpy(key->key_, bytes, kKeyBytes);
  r.key = std::move(key);
  return r;
}

KeyResult MessageKey::load_file(const std::string& path) {
  KeyResult r;
  const std::string shown = "key file " + printable(path, 256);
  BoundedRead file = read_bounded_file(path, kMaxKeyFileBytes);
  if (!file.ok) {
    r.error = shown + ": " + file.error;
    return r;
  }
  if (file.mode & (S_IRWXG | S_IRWXO)) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(file.mode & 07777));
    r.error = shown + ": readable or writable by others (mode " + mode +
              "); a shared secret must not be: chmod 600 " + printable(path, 256);
    sodium_memzero(file.text.data(), file.text.size());
    return r;
  }
  std::string& t = file.text;
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  uint8_t bytes[kKeyBytes];
  bool hex = t.size() == 2 * kKeyBytes;
  for (size_t i = 0; hex && i < kKeyBytes; ++i) {
    const int hi = hex_value(t[2 * i]), lo = hex_value(t[2 * i + 1]);
    hex = hi >= 0 && lo >= 0;
    bytes[i] = static_cast<uint8_t>(hi * 16 + lo);
  }
  sodium_memzero(t.data(), t.size());
  if (!hex) {
    r.error = shown + ": not a key (64 hex digits and an optional newline; 'amorph keygen FILE' "
                      "writes one)";
    return r;
  }
  r = from_bytes(bytes);
  sodium_memzero(bytes, sizeof bytes);
  return r;
}

void MessageKey::sign(uint8_t* message, size_t size) const noexcept {
  const size_t body = size - kMacBytes;
  crypto_auth(message + body, message, body, key_);
}

bool MessageKey::verify(const uint8_t* message, size_t size) const noexcept {
  if (size <= kMacBytes) return false;
  const size_t body = size - kMacBytes;
  return crypto_auth_verify(message + body, message, body, key_) == 0;
}

std::string write_key_file(const std::string& path) {
  if (!sodium_ready()) return "libsodium did not initialise";
  uint8_t bytes[kKeyBytes];
  crypto_auth_keygen(bytes);
  char text[2 * kKeyBytes + 2];
  sodium_bin2hex(text, sizeof text, bytes, kKeyBytes);
  sodium_memzero(bytes, sizeof bytes);
  text[2 * kKeyBytes] = '\n';
  const std::string shown = printable(path, 256);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) {
    sodium_memzero(text, sizeof text);
    return shown + ": " + std::strerror(errno) +
           (errno == EEXIST ? " (a key is never overwritten: remove it first)" : "");
  }
  const size_t want = 2 * kKeyBytes + 1;
  size_t done = 0;
  while (done < want) {
    const ssize_t n = ::write(fd, text + done, want - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<size_t>(n);
  }
  sodium_memzero(text, sizeof text);
  const bool synced = done == want && ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  if (!synced) {
    ::unlink(path.c_str());
    return shown + ": " + std::strerror(saved);
  }
  return "";
}

}  // namespace amorph::node
