// The LCM messages between a robot and the policy node: channel names, the checks every receiver
// runs, and the reasons it drops a message.
//
// What it is for: amorph serve (the node) and amorph sim (the bridge) both receive untrusted
// bytes from the network. Every receiver calls one of the decode_* functions below on the raw
// bytes; each returns Drop::kNone and a decoded message, or the one reason the bytes are refused.
// The shape fields are checked against the byte count before lcm-gen's decoder runs, because that
// decoder resizes its vectors to whatever count the bytes claim (a 4-byte lie could ask for
// gigabytes). The message types themselves are in schemas/*.lcm.
//
// Cost: decode_* allocate nothing once the message object's vectors have the capacity of the
// largest accepted message (reserve_* below); decode_morphology allocates for the strings.
// Encoding is the generated encode() into a caller's buffer (no allocation). The functions are
// thread-safe (no shared state) except that each message object belongs to one thread.
//
// With a MessageKey (auth.h), decode_* also drop a message whose MAC does not verify (bad_mac),
// after the shape checks and before the decoder runs.
//
// Failure: never a crash or an exception: every malformed input maps to a Drop reason.
#pragma once

#include <amorph_lcm/action_t.hpp>
#include <amorph_lcm/morphology_t.hpp>
#include <amorph_lcm/observation_t.hpp>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/node/auth.h"

namespace amorph::node {

// LCM's multicast group with ttl=0: packets never leave this host.
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

inline constexpr const char* kObservationChannel = "AMORPH_OBS";
inline constexpr const char* kActionChannel = "AMORPH_ACT";
inline constexpr const char* kMorphologyChannel = "AMORPH_MORPH";

// The three channels with an optional prefix ("ARM_" gives ARM_AMORPH_OBS, ...), so that
// separate fleets, or a recording and a live run, can share one LCM network (`--channel-prefix`
// on serve and sim). A prefix is at most kMaxChannelPrefix characters of [A-Za-z0-9_].
inline constexpr size_t kMaxChannelPrefix = 32;
struct Channels {
  std::string observations = kObservationChannel;
  std::string actions = kActionChannel;
  std::string announcements = kMorphologyChannel;
  // "" when the prefix is usable, else what is wrong with it.
  static std::string check_prefix(const std::string& prefix);
  static Channels with_prefix(const std::string& prefix);  // the prefix must pass check_prefix
};

// Announcements larger than this are refused whatever the receiver's limits.
inline constexpr int kMaxAnnouncedLimbs = 1024;
inline constexpr int kMaxNameBytes = 255;

// Why a receiver refused a message (or, for kSuperseded and kActFailed, an observation it had
// taken). One counter per reason in DropCounts.
enum class Drop : int {
  kNone = 0,
  kTruncated,           // shorter than the type hash plus the shape fields
  kWrongType,           // the type hash is not this message type's (garbage, or another type)
  kNoLimbs,             // n_limbs < 1
  kTooManyLimbs,        // n_limbs over the receiver's maximum
  kWrongFeatures,       // features_per_limb is not the policy's
  kSizeMismatch,        // an array count disagrees with n_limbs, or the bytes with the counts
  kDecodeFailed,        // the LCM decoder refused the bytes after the checks above passed
  kNonFinite,           // a NaN or infinity among the floats
  kBadMorphology,       // an announcement whose tree, names or hash are inconsistent
  kMorphologyMismatch,  // limb count or F disagree with the announcement of the same hash
  kTooManyRobots,       // more live robots than the node has slots
  kBadMac,              // a key is set and the message's MAC does not verify
  kUnannounced,         // an observation from a robot id and incarnation no announcement named
  kReplayed,            // an announcement of an incarnation the robot already left
  kSequenceJump,        // a sequence more than kMaxSequenceStep above the last one taken
  kStale,               // a sequence at or below one already taken (node) / answered late or
                        // for a previous incarnation (sim)
  kDuplicate,           // a second action for a step already answered (sim)
  kUnexpectedSequence,  // an action for a step the robot has not observed yet (sim)
  kOtherNode,           // an action from a second policy node while the first one answers (sim)
  kSuperseded,          // a newer observation replaced this one before the policy took it
  kActFailed,           // the policy refused the tokens (non-finite output)
  kUnsupportedGraph,    // an announced graph the policy cannot run (more children at a limb
                        // than a graph policy has message slots)
  kCount
};
inline constexpr int kDropReasons = static_cast<int>(Drop::kCount);

// Within one incarnation a robot's sequence rises by one per control step; a jump larger than
// this is refused (sequence_jump) unless the robot has been unserved for kResyncAfterNs, so that
// one corrupt or forged sequence cannot lock a robot out.
inline constexpr int64_t kMaxSequenceStep = int64_t{1} << 20;
// A robot none of whose observations was taken for this long gets its sequence re-based on the
// next one (its counter went backwards, or it was away): stale observations cannot lock it out.
inline constexpr int64_t kResyncAfterNs = 1'000'000'000;

// Short stable names ("too_many_limbs"), for stats and JSON.
const char* to_string(Drop drop) noexcept;

// One counter per reason. add() from one thread at a time per counter set is the intended use,
// but any thread may add or read (relaxed atomics: counts, not synchronisation).
class DropCounts {
 public:
  void add(Drop d) noexcept { n_[static_cast<int>(d)].fetch_add(1, std::memory_order_relaxed); }
  uint64_t get(Drop d) const noexcept {
    return n_[static_cast<int>(d)].load(std::memory_order_relaxed);
  }
  uint64_t total() const noexcept;  // every reason but kNone

 private:
  std::array<std::atomic<uint64_t>, kDropReasons> n_{};
};

// What the receiver of observations accepts.
struct ObservationLimits {
  int features_per_limb = 0;  // the policy's F
  int max_limbs = 0;          // the session's maximum
  // A graph policy's message slots on its graph (NetworkConfig::max_children; 0: any graph).
  int max_children = 0;
  GraphKind graph = GraphKind::kMorphology;
};

// Sizes in bytes of encoded messages (type hash included).
int observation_bytes(int n_tokens);
int action_bytes(int n_limbs);
// The largest announcement of n_limbs limbs that decode_morphology can accept (names of
// kMaxNameBytes each).
size_t max_morphology_bytes(int n_limbs);

// Give a message object the capacity of the largest message accepted, so that decoding into it
// (or filling it for encode) never allocates again.
void reserve_observation(amorph_lcm::observation_t* msg, int max_tokens);
void reserve_action(amorph_lcm::action_t* msg, int max_limbs);

// Checks raw observation bytes in this order: truncated, wrong_type, no_limbs, too_many_limbs,
// wrong_features, size_mismatch (n_tokens vs n_limbs x F, then the byte count), bad_mac (with a
// key), decode_failed, non_finite. On kNone *out holds the message; otherwise it is unspecified.
Drop decode_observation(const void* data, size_t size, const ObservationLimits& limits,
                        amorph_lcm::observation_t* out, const MessageKey* key = nullptr) noexcept;

// Checks raw action bytes: truncated, wrong_type, no_limbs, too_many_limbs (over max_limbs),
// size_mismatch, bad_mac, decode_failed, non_finite. Whether the robot, incarnation and
// sequence fit is the caller's.
Drop decode_action(const void* data, size_t size, int max_limbs, amorph_lcm::action_t* out,
                   const MessageKey* key = nullptr) noexcept;

// Checks raw announcement bytes: truncated, wrong_type, no_limbs, too_many_limbs (over
// kMaxAnnouncedLimbs), size_mismatch (every string's length walked against the bytes), bad_mac,
// decode_failed, then bad_morphology: parents[0] != -1, parents[i] outside [0, i), an empty or
// oversized name, features_per_limb < 1, incarnation 0, or a hash that is not morphology_hash()
// of the contents.
Drop decode_morphology(const void* data, size_t size, amorph_lcm::morphology_t* out,
                       const MessageKey* key = nullptr) noexcept;

// Encodes `msg` into buf (capacity bytes) and, with a key, signs it. Returns the encoded size,
// or 0 when it does not fit. Allocates nothing, no system call: usable on a real-time thread.
template <typename Message>
int encode_message(const Message& msg, uint8_t* buf, int capacity, const MessageKey* key) noexcept {
  const int size = msg.encode(buf, 0, capacity);
  if (size <= static_cast<int>(kMacBytes)) return 0;
  if (key) key->sign(buf, static_cast<size_t>(size));
  return size;
}

// A random non-zero 64-bit number (getrandom): a robot's incarnation, a node's id. Not real-time.
int64_t new_run_id();

// FNV-1a (64-bit) over F and the limb count (int32, little-endian), each name with its
// terminating zero, and each parent (int32, little-endian): the identity of a body.
int64_t morphology_hash(const std::vector<std::string>& limb_names,
                        const std::vector<int32_t>& parents, int features_per_limb);

}  // namespace amorph::node
