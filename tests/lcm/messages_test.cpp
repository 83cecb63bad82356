// The LCM messages: round trips through the generated encoder and every receiver check in
// amorph/node/messages.h, including lying counts, every truncation and random bytes; the MACs
// and key files of authenticated control (amorph/node/auth.h).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "amorph/node/messages.h"
#include "lcm/wire.h"
#include "support/temp_dir.h"

namespace amorph::node {
namespace {

using amorph_lcm::action_t;
using amorph_lcm::morphology_t;
using amorph_lcm::observation_t;

constexpr int kF = 19, kMaxLimbs = 32;
const ObservationLimits kLimits{kF, kMaxLimbs};

observation_t make_observation(int n_limbs, int F = kF) {
  observation_t m{};
  m.n_limbs = n_limbs;
  m.features_per_limb = F;
  m.n_tokens = n_limbs * F;
  m.robot_id = 7;
  m.incarnation = 0x1234'5678'9abc;
  m.sequence = 1'700'000'000'000'000 + 42;
  m.utime = 123456789;
  m.morphology_hash = -5;
  for (int i = 0; i < m.n_tokens; ++i) m.tokens.push_back(0.25f * i - 3.0f);
  return m;
}

template <typename M>
std::vector<uint8_t> encode(const M& m) {
  std::vector<uint8_t> b = amorph::testing::encode_message(m);
  EXPECT_EQ(static_cast<int>(b.size()), m.getEncodedSize()) << "encode failed";
  return b;
}

// Writes a big-endian int32 at a byte offset (how a liar changes a count in place).
void poke_i32(std::vector<uint8_t>& b, int offset, int32_t v) {
  ASSERT_EQ(__int32_t_encode_array(b.data(), offset, static_cast<int>(b.size()), &v, 1), 4);
}

Drop decode_obs(const std::vector<uint8_t>& b) {
  observation_t out{};
  return decode_observation(b.data(), b.size(), kLimits, &out);
}

TEST(Messages, ObservationRoundTrip) {
  const observation_t m = make_observation(7);
  const auto b = encode(m);
  EXPECT_EQ(static_cast<int>(b.size()), observation_bytes(m.n_tokens));
  observation_t out{};
  ASSERT_EQ(decode_observation(b.data(), b.size(), kLimits, &out), Drop::kNone);
  EXPECT_EQ(out.n_limbs, 7);
  EXPECT_EQ(out.features_per_limb, kF);
  EXPECT_EQ(out.robot_id, 7);
  EXPECT_EQ(out.sequence, m.sequence);
  EXPECT_EQ(out.incarnation, m.incarnation);
  EXPECT_EQ(out.utime, m.utime);
  EXPECT_EQ(out.morphology_hash, -5);
  EXPECT_EQ(out.tokens, m.tokens);
}

TEST(Messages, ShapeFieldOffsetsMatchTheGeneratedEncoder) {
  // The checks read n_limbs, features and n_tokens at fixed offsets before decoding; a changed
  // .lcm field order would make these reads wrong, so hold them to the encoder.
  observation_t m = make_observation(3);
  auto b = encode(m);
  int32_t v = 0;
  __int32_t_decode_array(b.data(), 8, static_cast<int>(b.size()), &v, 1);
  EXPECT_EQ(v, 3);
  __int32_t_decode_array(b.data(), 12, static_cast<int>(b.size()), &v, 1);
  EXPECT_EQ(v, kF);
  __int32_t_decode_array(b.data(), 16, static_cast<int>(b.size()), &v, 1);
  EXPECT_EQ(v, 3 * kF);
  action_t a{};
  a.n_limbs = 5;
  a.actions.assign(5, 0.5f);
  auto ab = encode(a);
  __int32_t_decode_array(ab.data(), 8, static_cast<int>(ab.size()), &v, 1);
  EXPECT_EQ(v, 5);
  EXPECT_EQ(static_cast<int>(ab.size()), action_bytes(5));
  // The mac field is the last kMacBytes of every message (sign() and verify() rely on it).
  for (uint8_t& x : m.mac) x = 0xa5;
  b = encode(m);
  for (size_t i = b.size() - kMacBytes; i < b.size(); ++i) EXPECT_EQ(b[i], 0xa5) << i;
  morphology_t mm{};
  mm.n_limbs = 1;
  mm.limb_names = {"torso"};
  mm.parents = {-1};
  for (uint8_t& x : mm.mac) x = 0x5a;
  auto mb = encode(mm);
  for (size_t i = mb.size() - kMacBytes; i < mb.size(); ++i) EXPECT_EQ(mb[i], 0x5a) << i;
  // morphology_t's strings start after n_limbs, robot_id, F, incarnation and the hash.
  __int32_t_decode_array(mb.data(), 36, static_cast<int>(mb.size()), &v, 1);
  EXPECT_EQ(v, 1) << "the (empty) name's length field, with its zero";
}

TEST(Messages, ObservationEveryRule) {
  EXPECT_EQ(decode_obs(std::vector<uint8_t>(5, 0)), Drop::kTruncated);
  EXPECT_EQ(decode_obs({}), Drop::kTruncated);
  {
    auto b = encode(make_observation(4));
    b[0] ^= 0x40;  // the type hash
    EXPECT_EQ(decode_obs(b), Drop::kWrongType);
  }
  {
    action_t a{};  // another type on the observation channel
    a.n_limbs = 4;
    a.actions.assign(4, 0.0f);
    EXPECT_EQ(decode_obs(encode(a)), Drop::kWrongType);
  }
  {
    observation_t m = make_observation(1);
    m.n_limbs = 0;
    m.n_tokens = 0;
    m.tokens.clear();
    EXPECT_EQ(decode_obs(encode(m)), Drop::kNoLimbs);
    m.n_limbs = -3;
    EXPECT_EQ(decode_obs(encode(m)), Drop::kNoLimbs);
  }
  EXPECT_EQ(decode_obs(encode(make_observation(kMaxLimbs))), Drop::kNone);
  EXPECT_EQ(decode_obs(encode(make_observation(kMaxLimbs + 1))), Drop::kTooManyLimbs);
  EXPECT_EQ(decode_obs(encode(make_observation(4, 21))), Drop::kWrongFeatures);
  {
    observation_t m = make_observation(4);
    m.n_tokens -= 1;  // the array disagrees with n_limbs x F
    m.tokens.pop_back();
    EXPECT_EQ(decode_obs(encode(m)), Drop::kSizeMismatch);
  }
  {
    auto b = encode(make_observation(4));
    b.pop_back();  // truncated inside the tokens
    EXPECT_EQ(decode_obs(b), Drop::kSizeMismatch);
    b.push_back(0);
    b.push_back(0);  // a trailing byte
    EXPECT_EQ(decode_obs(b), Drop::kSizeMismatch);
  }
  for (float bad : {NAN, INFINITY, -INFINITY}) {
    observation_t m = make_observation(4);
    m.tokens[30] = bad;
    EXPECT_EQ(decode_obs(encode(m)), Drop::kNonFinite) << bad;
  }
}

TEST(Messages, LyingCountsAllocateNothingAndAreRefused) {
  // lcm-gen's decoder would resize to the claimed count before checking the bytes: the checks
  // must refuse first. A decode target with no capacity shows whether anything was resized.
  auto b = encode(make_observation(2));
  for (int32_t lie : {INT32_MAX, INT32_MIN, -1, 2 * kF + 1, 1 << 28}) {
    auto c = b;
    poke_i32(c, 16, lie);  // n_tokens
    observation_t out{};
    EXPECT_EQ(decode_observation(c.data(), c.size(), kLimits, &out), Drop::kSizeMismatch) << lie;
    EXPECT_EQ(out.tokens.capacity(), 0u);
  }
  {
    // Consistent counts, but the bytes are not there.
    auto c = b;
    poke_i32(c, 8, kMaxLimbs);
    poke_i32(c, 16, kMaxLimbs * kF);
    EXPECT_EQ(decode_obs(c), Drop::kSizeMismatch);
  }
}

TEST(Messages, EveryTruncationAndRandomBytesAreRefused) {
  const auto b = encode(make_observation(6));
  for (size_t n = 0; n < b.size(); ++n) {
    std::vector<uint8_t> c(b.begin(), b.begin() + n);
    EXPECT_NE(decode_obs(c), Drop::kNone) << "prefix " << n;
  }
  std::mt19937 rng(5);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> g(rng() % 400);
    for (auto& x : g) x = static_cast<uint8_t>(rng());
    EXPECT_NE(decode_obs(g), Drop::kNone);
  }
  // Flipped bytes after the hash: whatever comes out is a drop reason or a message that passed
  // every check (a flipped token bit gives another finite token), never a crash.
  for (size_t i = 8; i < b.size(); ++i) {
    auto c = b;
    c[i] ^= 0xff;
    observation_t out{};
    Drop d = decode_observation(c.data(), c.size(), kLimits, &out);
    if (d == Drop::kNone) {
      EXPECT_GE(i, 20u) << "a shape byte flipped and the message still passed";
    }
  }
}

TEST(Messages, ActionRoundTripAndRules) {
  action_t a{};
  a.n_limbs = 6;
  a.robot_id = 3;
  a.sequence = 99;
  a.compute_us = 12.5f;
  a.batch_robots = 4;
  for (int i = 0; i < 6; ++i) a.actions.push_back(-1.0f + 0.3f * i);
  auto b = encode(a);
  action_t out{};
  ASSERT_EQ(decode_action(b.data(), b.size(), kMaxLimbs, &out), Drop::kNone);
  EXPECT_EQ(out.robot_id, 3);
  EXPECT_EQ(out.sequence, 99);
  EXPECT_EQ(out.compute_us, 12.5f);
  EXPECT_EQ(out.batch_robots, 4);
  EXPECT_EQ(out.actions, a.actions);

  EXPECT_EQ(decode_action(b.data(), 7, kMaxLimbs, &out), Drop::kTruncated);
  EXPECT_EQ(decode_action(b.data(), b.size(), 5, &out), Drop::kTooManyLimbs);
  EXPECT_EQ(decode_action(b.data(), b.size() - 1, kMaxLimbs, &out), Drop::kSizeMismatch);
  auto obs = encode(make_observation(6));
  EXPECT_EQ(decode_action(obs.data(), obs.size(), kMaxLimbs, &out), Drop::kWrongType);
  auto c = b;
  poke_i32(c, 8, 0);
  EXPECT_EQ(decode_action(c.data(), c.size(), kMaxLimbs, &out), Drop::kNoLimbs);
  poke_i32(c, 8, INT32_MAX);
  EXPECT_EQ(decode_action(c.data(), c.size(), kMaxLimbs, &out), Drop::kTooManyLimbs);
  poke_i32(c, 8, 7);  // one more limb than the bytes hold
  EXPECT_EQ(decode_action(c.data(), c.size(), kMaxLimbs, &out), Drop::kSizeMismatch);
  a.actions[2] = NAN;
  auto n = encode(a);
  EXPECT_EQ(decode_action(n.data(), n.size(), kMaxLimbs, &out), Drop::kNonFinite);
  a.actions[2] = 0;
  a.compute_us = INFINITY;
  n = encode(a);
  EXPECT_EQ(decode_action(n.data(), n.size(), kMaxLimbs, &out), Drop::kNonFinite);
  for (size_t k = 0; k < b.size(); ++k)
    EXPECT_NE(decode_action(b.data(), k, kMaxLimbs, &out), Drop::kNone) << "prefix " << k;
}

morphology_t make_morphology() {
  morphology_t m{};
  m.limb_names = {"torso", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"};
  m.parents = {-1, 0, 1, 2, 0, 4, 5};
  m.n_limbs = 7;
  m.robot_id = 2;
  m.features_per_limb = kF;
  m.incarnation = 31;
  m.name = "walker_7_main";
  m.morphology_hash = morphology_hash(m.limb_names, m.parents, kF);
  return m;
}

Drop decode_morph(const std::vector<uint8_t>& b) {
  morphology_t out{};
  return decode_morphology(b.data(), b.size(), &out);
}

TEST(Messages, MorphologyRoundTripAndRules) {
  const morphology_t m = make_morphology();
  const auto b = encode(m);
  morphology_t out{};
  ASSERT_EQ(decode_morphology(b.data(), b.size(), &out), Drop::kNone);
  EXPECT_EQ(out.limb_names, m.limb_names);
  EXPECT_EQ(out.parents, m.parents);
  EXPECT_EQ(out.name, m.name);
  EXPECT_EQ(out.morphology_hash, m.morphology_hash);

  for (size_t k = 0; k < b.size(); ++k)
    EXPECT_NE(decode_morph(std::vector<uint8_t>(b.begin(), b.begin() + k)), Drop::kNone) << k;
  {
    morphology_t x = make_morphology();
    x.parents[0] = 0;
    x.morphology_hash = morphology_hash(x.limb_names, x.parents, kF);
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
    x.parents = {-1, 0, 1, 5, 0, 4, 5};  // a parent after its child
    x.morphology_hash = morphology_hash(x.limb_names, x.parents, kF);
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
  }
  {
    morphology_t x = make_morphology();
    x.morphology_hash ^= 1;
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
    x = make_morphology();
    x.incarnation = 0;  // senders draw a non-zero one
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
  }
  {
    morphology_t x = make_morphology();
    x.limb_names[3] = "";
    x.morphology_hash = morphology_hash(x.limb_names, x.parents, kF);
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
    x.limb_names[3] = std::string(kMaxNameBytes + 1, 'a');
    x.morphology_hash = morphology_hash(x.limb_names, x.parents, kF);
    EXPECT_EQ(decode_morph(encode(x)), Drop::kBadMorphology);
  }
  {
    // String lengths that lie: zero (lcm-gen would assign length -1), negative, past the end.
    const int first_name_len_at = 36;
    for (int32_t lie : {0, -7, 1 << 30, 1000}) {
      auto c = b;
      poke_i32(c, first_name_len_at, lie);
      EXPECT_EQ(decode_morph(c), Drop::kSizeMismatch) << lie;
    }
    auto c = b;
    c[first_name_len_at + 4 + static_cast<int>(m.name.size())] = 'x';  // no terminating zero
    EXPECT_EQ(decode_morph(c), Drop::kSizeMismatch);
  }
  {
    auto c = b;
    poke_i32(c, 8, kMaxAnnouncedLimbs + 1);
    EXPECT_EQ(decode_morph(c), Drop::kTooManyLimbs);
    poke_i32(c, 8, 0);
    EXPECT_EQ(decode_morph(c), Drop::kNoLimbs);
    poke_i32(c, 8, 8);  // one more limb than the bytes hold
    EXPECT_EQ(decode_morph(c), Drop::kSizeMismatch);
  }
  std::mt19937 rng(9);
  for (int trial = 0; trial < 3000; ++trial) {
    auto c = b;
    for (int k = 0; k < 3; ++k) c[8 + rng() % (c.size() - 8)] = static_cast<uint8_t>(rng());
    morphology_t o{};
    (void)decode_morphology(c.data(), c.size(), &o);  // must return, whatever it says
  }
}

TEST(Messages, MorphologyHashSeesEveryPart) {
  const morphology_t m = make_morphology();
  const int64_t h = morphology_hash(m.limb_names, m.parents, kF);
  EXPECT_EQ(h, morphology_hash(m.limb_names, m.parents, kF));
  EXPECT_NE(h, morphology_hash(m.limb_names, m.parents, 21));
  auto names = m.limb_names;
  names[6] = "foot_right";
  EXPECT_NE(h, morphology_hash(names, m.parents, kF));
  auto parents = m.parents;
  parents[6] = 4;
  EXPECT_NE(h, morphology_hash(m.limb_names, parents, kF));
  // The zero after each name separates them: ("ab","c") is not ("a","bc").
  EXPECT_NE(morphology_hash({"ab", "c"}, {-1, 0}, kF), morphology_hash({"a", "bc"}, {-1, 0}, kF));
}

std::shared_ptr<const MessageKey> test_key(uint8_t seed) {
  uint8_t bytes[kKeyBytes];
  for (size_t i = 0; i < kKeyBytes; ++i) bytes[i] = static_cast<uint8_t>(seed + 31 * i);
  KeyResult k = MessageKey::from_bytes(bytes);
  EXPECT_TRUE(k.ok()) << k.error;
  return k.key;
}

// Authenticated control: a signed message of each type decodes under its key, and one flipped
// bit anywhere (or another key, or no signature) is refused. The MAC itself is libsodium's
// crypto_auth; this checks that every byte is covered and that the field sits where sign() puts
// it.
TEST(Messages, EverySignedByteIsCoveredByTheMac) {
  const auto key = test_key(1), other = test_key(2);
  const auto obs = amorph::testing::encode_message(make_observation(3), key.get());
  const auto morph = amorph::testing::encode_message(make_morphology(), key.get());
  action_t a{};
  a.n_limbs = 2;
  a.incarnation = 5;
  a.node_id = 6;
  a.actions = {0.5f, -0.5f};
  const auto act = amorph::testing::encode_message(a, key.get());
  observation_t o{};
  morphology_t m{};
  action_t ao{};
  ASSERT_EQ(decode_observation(obs.data(), obs.size(), kLimits, &o, key.get()), Drop::kNone);
  ASSERT_EQ(decode_morphology(morph.data(), morph.size(), &m, key.get()), Drop::kNone);
  ASSERT_EQ(decode_action(act.data(), act.size(), kMaxLimbs, &ao, key.get()), Drop::kNone);
  // Without a key the MAC is not looked at; under another key, or unsigned, it is refused.
  EXPECT_EQ(decode_observation(obs.data(), obs.size(), kLimits, &o), Drop::kNone);
  EXPECT_EQ(decode_observation(obs.data(), obs.size(), kLimits, &o, other.get()), Drop::kBadMac);
  const auto unsigned_obs = amorph::testing::encode_message(make_observation(3));
  EXPECT_EQ(decode_observation(unsigned_obs.data(), unsigned_obs.size(), kLimits, &o, key.get()),
            Drop::kBadMac);
  for (size_t bit = 0; bit < 8 * obs.size(); ++bit) {
    auto c = obs;
    c[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    ASSERT_NE(decode_observation(c.data(), c.size(), kLimits, &o, key.get()), Drop::kNone) << bit;
  }
  for (size_t bit = 0; bit < 8 * morph.size(); ++bit) {
    auto c = morph;
    c[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    ASSERT_NE(decode_morphology(c.data(), c.size(), &m, key.get()), Drop::kNone) << bit;
  }
  for (size_t bit = 0; bit < 8 * act.size(); ++bit) {
    auto c = act;
    c[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    ASSERT_NE(decode_action(c.data(), c.size(), kMaxLimbs, &ao, key.get()), Drop::kNone) << bit;
  }
}

TEST(Messages, KeyFilesAreReadStrictlyAndNeverOverwritten) {
  amorph::testing::TempDir dir("amorph_key_test");
  const std::string path = dir.path() + "/key";
  ASSERT_EQ(write_key_file(path), "");
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  KeyResult k = MessageKey::load_file(path);
  ASSERT_TRUE(k.ok()) << k.error;
  const std::string again = write_key_file(path);
  EXPECT_NE(again.find("never overwritten"), std::string::npos) << again;
  EXPECT_TRUE(MessageKey::load_file(path).ok()) << "the refused overwrite changed the file";
  // Two new keys differ; a message signed under one does not verify under the other.
  const std::string path2 = dir.path() + "/key2";
  ASSERT_EQ(write_key_file(path2), "");
  KeyResult k2 = MessageKey::load_file(path2);
  ASSERT_TRUE(k2.ok());
  auto signed_obs = amorph::testing::encode_message(make_observation(2), k.key.get());
  EXPECT_TRUE(k.key->verify(signed_obs.data(), signed_obs.size()));
  EXPECT_FALSE(k2.key->verify(signed_obs.data(), signed_obs.size()));

  auto write = [&](const std::string& name, const std::string& text, mode_t mode) {
    const std::string p = dir.path() + "/" + name;
    std::ofstream(p) << text;
    ::chmod(p.c_str(), mode);
    return p;
  };
  const std::string hex(64, 'a');
  EXPECT_TRUE(MessageKey::load_file(write("crlf", hex + "\r\n", 0600)).ok());
  EXPECT_TRUE(MessageKey::load_file(write("upper", std::string(64, 'F'), 0400)).ok());
  auto refused = [](const std::string& p, const char* why) {
    KeyResult r = MessageKey::load_file(p);
    EXPECT_FALSE(r.ok()) << p;
    EXPECT_NE(r.error.find(why), std::string::npos) << r.error;
  };
  refused(write("open", hex, 0644), "chmod 600");
  refused(write("group", hex, 0640), "mode 0640");
  refused(write("short", hex.substr(2), 0600), "64 hex digits");
  refused(write("bad", std::string(63, 'a') + "g", 0600), "64 hex digits");
  refused(write("big", std::string(kMaxKeyFileBytes + 1, 'a'), 0600), "limit");
  refused(dir.path(), "directory");
  refused(dir.path() + "/missing", "No such file");
  const std::string fifo = dir.path() + "/fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  refused(fifo, "not a regular file");  // and returns: O_NONBLOCK
}

TEST(Messages, RunIdsAreNonZeroAndDistinct) {
  std::vector<int64_t> ids;
  for (int i = 0; i < 1000; ++i) ids.push_back(new_run_id());
  for (int64_t id : ids) EXPECT_NE(id, 0);
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(std::adjacent_find(ids.begin(), ids.end()), ids.end());
}

TEST(Messages, DropNamesAreDistinct) {
  for (int i = 0; i < kDropReasons; ++i)
    for (int j = i + 1; j < kDropReasons; ++j)
      EXPECT_STRNE(to_string(static_cast<Drop>(i)), to_string(static_cast<Drop>(j)));
}

}  // namespace
}  // namespace amorph::node
