// MessageKey: the shared secret that authenticates LCM messages (`--auth-key FILE` on `amorph
// serve` and `amorph sim`; NodeOptions::auth_key and BridgeOptions::auth_key in the library).
//
// What it is for: with a key, every observation_t, action_t and morphology_t carries a MAC over
// all of its bytes before the `mac` field (its last 32 bytes), and receivers drop messages whose
// MAC does not verify (counted as bad_mac). Replays are refused by the protocol, not here: a
// sequence must rise within an incarnation, an action must answer the step a robot awaits, and
// an incarnation a robot has left is not taken back (docs/lcm.md, "Authenticated control").
//
// The MAC is libsodium's crypto_auth (HMAC-SHA-512-256): a well-kept library, not our own
// cryptography. The key is 32 random bytes, kept in a file as 64 hex digits (write_key_file).
//
// Cost: load_file() and write_key_file() allocate and do file I/O (start-up only). sign() and
// verify() allocate nothing, take no lock and make no system call: sign() runs inside the node's
// real-time inference step (checked by RealtimeSanitizer and the counting allocator). Thread
// safety: a MessageKey is immutable after creation; any thread may sign and verify.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace amorph::node {

inline constexpr size_t kMacBytes = 32;       // crypto_auth_BYTES
inline constexpr size_t kKeyBytes = 32;       // crypto_auth_KEYBYTES
inline constexpr size_t kMaxKeyFileBytes = 4096;

class MessageKey;
struct KeyResult {
  std::shared_ptr<const MessageKey> key;  // null on failure
  std::string error;
  bool ok() const { return key != nullptr; }
};

class MessageKey {
 public:
  // Reads a key file: a regular file of at most kMaxKeyFileBytes, not readable or writable by
  // group or others (like ssh's private keys), holding 64 hex digits and an optional newline.
  static KeyResult load_file(const std::string& path);
  // A key from its 32 bytes (for programs that keep keys elsewhere, and for tests).
  static KeyResult from_bytes(const uint8_t (&bytes)[kKeyBytes]);

  // message: a whole encoded message whose last kMacBytes are its mac field (size > kMacBytes).
  // sign() writes the MAC of the bytes before the field into it.
  void sign(uint8_t* message, size_t size) const noexcept;
  // True when the field holds the MAC of the bytes before it (constant-time comparison).
  bool verify(const uint8_t* message, size_t size) const noexcept;

  ~MessageKey();  // wipes the key bytes
  MessageKey(const MessageKey&) = delete;
  MessageKey& operator=(const MessageKey&) = delete;

 private:
  MessageKey() = default;
  unsigned char key_[kKeyBytes] = {};
};

// Writes a new random key to `path` as 64 hex digits and a newline, mode 0600; refuses to replace
// an existing file. Returns "" or what failed.
std::string write_key_file(const std::string& path);

}  // namespace amorph::node
