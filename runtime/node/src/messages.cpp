// Receivers' checks for the LCM messages. The byte offsets below follow the field order in
// schemas/*.lcm (shape fields first); tests/lcm/messages_test.cpp holds them to the generated
// encoder.
#include "amorph/node/messages.h"

#include <sys/random.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "amorph/body_graph.h"

namespace amorph::node {
namespace {

using amorph_lcm::action_t;
using amorph_lcm::morphology_t;
using amorph_lcm::observation_t;

constexpr int kHashBytes = 8;
// observation_t: n_limbs, features_per_limb, n_tokens, then the rest.
constexpr int kObsLimbsAt = 8, kObsFeaturesAt = 12, kObsTokensCountAt = 16;
// action_t: n_limbs first.
constexpr int kActLimbsAt = 8;
// morphology_t: n_limbs, robot_id, features_per_limb, incarnation, morphology_hash, then the
// strings, the parents and the mac.
constexpr int kMorphLimbsAt = 8, kMorphStringsAt = 36;

// Reads a big-endian int32 (LCM's wire order) with LCM's own decoder; false if out of range.
// (LCM's maxlen counts from the offset.)
bool read_i32(const void* data, size_t size, size_t offset, int32_t* v) {
  if (offset > size || size - offset < 4) return false;
  return __int32_t_decode_array(data, static_cast<int>(offset), static_cast<int>(size - offset),
                                v, 1) == 4;
}

// The common header: enough bytes for the hash and `shape_end` bytes of shape fields, and the
// expected type hash.
Drop check_header(const void* data, size_t size, int shape_end, int64_t expected_hash) {
  if (size < static_cast<size_t>(shape_end)) {
    // Too short for the shape fields, but a foreign type is the better diagnosis when the hash
    // is there and wrong.
    int64_t hash = 0;
    if (size >= kHashBytes && __int64_t_decode_array(data, 0, static_cast<int>(size), &hash, 1) ==
                                  8 && hash != expected_hash)
      return Drop::kWrongType;
    return Drop::kTruncated;
  }
  int64_t hash = 0;
  __int64_t_decode_array(data, 0, static_cast<int>(size), &hash, 1);
  return hash == expected_hash ? Drop::kNone : Drop::kWrongType;
}

bool all_finite(const float* v, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

// One LCM string at *pos: int32 length (terminating zero included), the bytes, the zero.
// Advances *pos; false when it does not fit or is not terminated. *chars: length without the zero.
bool walk_string(const uint8_t* data, size_t size, size_t* pos, int32_t* chars) {
  int32_t len = 0;
  if (!read_i32(data, size, *pos, &len)) return false;
  *pos += 4;
  if (len < 1 || static_cast<size_t>(len) > size - *pos) return false;
  if (data[*pos + len - 1] != 0) return false;
  *chars = len - 1;
  *pos += static_cast<size_t>(len);
  return true;
}

// With a key: the MAC over the bytes, checked once their count is known to be right.
bool mac_ok(const void* data, size_t size, const MessageKey* key) {
  return !key || key->verify(static_cast<const uint8_t*>(data), size);
}

}  // namespace

std::string Channels::check_prefix(const std::string& prefix) {
  if (prefix.size() > kMaxChannelPrefix)
    return "a channel prefix has at most " + std::to_string(kMaxChannelPrefix) + " characters";
  for (char c : prefix)
    if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'))
      return "a channel prefix is letters, digits and '_' only";
  return "";
}

Channels Channels::with_prefix(const std::string& prefix) {
  Channels c;
  c.observations = prefix + kObservationChannel;
  c.actions = prefix + kActionChannel;
  c.announcements = prefix + kMorphologyChannel;
  return c;
}

const char* to_string(Drop drop) noexcept {
  switch (drop) {
    case Drop::kNone: return "none";
    case Drop::kTruncated: return "truncated";
    case Drop::kWrongType: return "wrong_type";
    case Drop::kNoLimbs: return "no_limbs";
    case Drop::kTooManyLimbs: return "too_many_limbs";
    case Drop::kWrongFeatures: return "wrong_features";
    case Drop::kSizeMismatch: return "size_mismatch";
    case Drop::kDecodeFailed: return "decode_failed";
    case Drop::kNonFinite: return "non_finite";
    case Drop::kBadMorphology: return "bad_morphology";
    case Drop::kMorphologyMismatch: return "morphology_mismatch";
    case Drop::kTooManyRobots: return "too_many_robots";
    case Drop::kBadMac: return "bad_mac";
    case Drop::kUnannounced: return "unannounced";
    case Drop::kReplayed: return "replayed";
    case Drop::kSequenceJump: return "sequence_jump";
    case Drop::kStale: return "stale";
    case Drop::kDuplicate: return "duplicate";
    case Drop::kUnexpectedSequence: return "unexpected_sequence";
    case Drop::kOtherNode: return "other_node";
    case Drop::kSuperseded: return "superseded";
    case Drop::kActFailed: return "act_failed";
    case Drop::kUnsupportedGraph: return "unsupported_graph";
    case Drop::kCount: break;
  }
  return "unknown";
}

uint64_t DropCounts::total() const noexcept {
  uint64_t t = 0;
  for (int i = 1; i < kDropReasons; ++i) t += n_[i].load(std::memory_order_relaxed);
  return t;
}

int observation_bytes(int n_tokens) {
  static const int fixed = observation_t{}.getEncodedSize();  // n_tokens is 0 in a fresh one
  return fixed + 4 * n_tokens;
}

int action_bytes(int n_limbs) {
  static const int fixed = action_t{}.getEncodedSize();
  return fixed + 4 * n_limbs;
}

size_t max_morphology_bytes(int n_limbs) {
  const size_t n = static_cast<size_t>(n_limbs), string = 4 + kMaxNameBytes + 1;
  return kMorphStringsAt + string + n * (string + 4) + kMacBytes;
}

void reserve_observation(observation_t* msg, int max_tokens) {
  msg->tokens.reserve(static_cast<size_t>(max_tokens));
  (void)observation_t::getHash();  // the hash is a function-local static: compute it now
}

void reserve_action(action_t* msg, int max_limbs) {
  msg->actions.reserve(static_cast<size_t>(max_limbs));
  (void)action_t::getHash();
}

int64_t new_run_id() {
  int64_t id = 0;
  while (id == 0) {
    if (getrandom(&id, sizeof id, 0) != static_cast<ssize_t>(sizeof id) && errno != EINTR) {
      // No getrandom (very old kernel): the clock and the address of a local, still unlikely
      // to repeat between two runs.
      timespec t{};
      clock_gettime(CLOCK_REALTIME, &t);
      id = (static_cast<int64_t>(t.tv_sec) << 30) ^ t.tv_nsec ^ reinterpret_cast<intptr_t>(&t);
    }
  }
  return id;
}

Drop decode_observation(const void* data, size_t size, const ObservationLimits& limits,
                        observation_t* out, const MessageKey* key) noexcept {
  if (Drop d = check_header(data, size, kObsTokensCountAt + 4, observation_t::getHash());
      d != Drop::kNone)
    return d;
  int32_t n_limbs = 0, features = 0, n_tokens = 0;
  read_i32(data, size, kObsLimbsAt, &n_limbs);
  read_i32(data, size, kObsFeaturesAt, &features);
  read_i32(data, size, kObsTokensCountAt, &n_tokens);
  if (n_limbs < 1) return Drop::kNoLimbs;
  if (n_limbs > limits.max_limbs) return Drop::kTooManyLimbs;
  if (features != limits.features_per_limb) return Drop::kWrongFeatures;
  if (static_cast<int64_t>(n_tokens) != static_cast<int64_t>(n_limbs) * features)
    return Drop::kSizeMismatch;
  if (size != static_cast<size_t>(observation_bytes(n_tokens))) return Drop::kSizeMismatch;
  if (!mac_ok(data, size, key)) return Drop::kBadMac;
  try {  // cannot throw after the checks above; kept so that no input can escape as an exception
    if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
      return Drop::kDecodeFailed;
  } catch (...) {
    return Drop::kDecodeFailed;
  }
  if (!all_finite(out->tokens.data(), out->tokens.size())) return Drop::kNonFinite;
  return Drop::kNone;
}

Drop decode_action(const void* data, size_t size, int max_limbs, action_t* out,
                   const MessageKey* key) noexcept {
  if (Drop d = check_header(data, size, kActLimbsAt + 4, action_t::getHash()); d != Drop::kNone)
    return d;
  int32_t n_limbs = 0;
  read_i32(data, size, kActLimbsAt, &n_limbs);
  if (n_limbs < 1) return Drop::kNoLimbs;
  if (n_limbs > max_limbs) return Drop::kTooManyLimbs;
  if (size != static_cast<size_t>(action_bytes(n_limbs))) return Drop::kSizeMismatch;
  if (!mac_ok(data, size, key)) return Drop::kBadMac;
  try {
    if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
      return Drop::kDecodeFailed;
  } catch (...) {
    return Drop::kDecodeFailed;
  }
  if (!all_finite(out->actions.data(), out->actions.size()) || !std::isfinite(out->compute_us))
    return Drop::kNonFinite;
  return Drop::kNone;
}

Drop decode_morphology(const void* data, size_t size, morphology_t* out,
                       const MessageKey* key) noexcept {
  if (Drop d = check_header(data, size, kMorphStringsAt, morphology_t::getHash());
      d != Drop::kNone)
    return d;
  int32_t n_limbs = 0;
  read_i32(data, size, kMorphLimbsAt, &n_limbs);
  if (n_limbs < 1) return Drop::kNoLimbs;
  if (n_limbs > kMaxAnnouncedLimbs) return Drop::kTooManyLimbs;
  // Walk every string before lcm-gen's decoder sees them: it trusts their lengths.
  const auto* bytes = static_cast<const uint8_t*>(data);
  size_t pos = kMorphStringsAt;
  int32_t chars = 0;
  bool names_ok = true;
  if (!walk_string(bytes, size, &pos, &chars)) return Drop::kSizeMismatch;
  names_ok = chars <= kMaxNameBytes;
  for (int32_t i = 0; i < n_limbs; ++i) {
    if (!walk_string(bytes, size, &pos, &chars)) return Drop::kSizeMismatch;
    names_ok = names_ok && chars >= 1 && chars <= kMaxNameBytes;
  }
  if (size - pos != 4 * static_cast<size_t>(n_limbs) + kMacBytes) return Drop::kSizeMismatch;
  if (!mac_ok(data, size, key)) return Drop::kBadMac;
  try {
    if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
      return Drop::kDecodeFailed;
  } catch (...) {
    return Drop::kDecodeFailed;
  }
  if (!names_ok || out->features_per_limb < 1 || out->incarnation == 0) return Drop::kBadMorphology;
  for (const std::string& s : out->limb_names)
    if (std::memchr(s.data(), 0, s.size())) return Drop::kBadMorphology;
  static_assert(sizeof(int) == sizeof(int32_t));
  if (!is_preorder_tree(out->parents.data(), n_limbs)) return Drop::kBadMorphology;
  try {
    if (morphology_hash(out->limb_names, out->parents, out->features_per_limb) !=
        out->morphology_hash)
      return Drop::kBadMorphology;
  } catch (...) {
    return Drop::kDecodeFailed;
  }
  return Drop::kNone;
}

int64_t morphology_hash(const std::vector<std::string>& limb_names,
                        const std::vector<int32_t>& parents, int features_per_limb) {
  uint64_t h = 14695981039346656037ull;
  auto byte = [&](uint8_t b) { h = (h ^ b) * 1099511628211ull; };
  auto i32 = [&](int32_t v) {  // little-endian, whatever the host
    const auto u = static_cast<uint32_t>(v);
    for (int k = 0; k < 4; ++k) byte(static_cast<uint8_t>(u >> (8 * k)));
  };
  i32(features_per_limb);
  i32(static_cast<int32_t>(limb_names.size()));
  for (const std::string& s : limb_names) {
    for (char c : s) byte(static_cast<uint8_t>(c));
    byte(0);
  }
  for (int32_t p : parents) i32(p);
  return static_cast<int64_t>(h);
}

}  // namespace amorph::node
