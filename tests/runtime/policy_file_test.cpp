// Loading policy files: the round trip, and every way a file can be wrong — each refused with a
// typed error and a message, never a crash: truncation at every offset, every flipped byte,
// foreign and random files, bad configurations and out-of-range values, missing / extra /
// misshapen tensors, NaN weights, checksum mismatches (whole file and weights), newer and older
// format versions, FIFOs, directories and oversized files.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "amorph/policy.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"
#include "policy_generated.h"
#include "support/random_policy.h"

namespace amorph {
namespace {

NetworkConfig small_config() {
  NetworkConfig c = testing::paper_actor_config();
  c.transformer().d_model = 16;
  c.transformer().heads = 2;
  c.transformer().ff_dim = 24;
  c.transformer().layers = 2;
  c.transformer().encoder_scale = 4.0f;
  return c;
}

LoadResult load(const std::vector<uint8_t>& bytes) {
  return Policy::load_buffer(bytes.data(), bytes.size());
}

// A minimal flatbuffer field patcher (test-only): overwrites scalar field `field` of the table at
// `table` (a byte offset), following the vtable as the flatbuffers format defines it.
uint32_t read_u32(const std::vector<uint8_t>& b, size_t at) {
  uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}
size_t field_address(const std::vector<uint8_t>& b, size_t table, int field) {
  int32_t soffset;
  std::memcpy(&soffset, b.data() + table, 4);
  const size_t vtable = table - soffset;
  uint16_t vt_size, off;
  std::memcpy(&vt_size, b.data() + vtable, 2);
  if (4 + 2 * static_cast<size_t>(field) >= vt_size) return 0;
  std::memcpy(&off, b.data() + vtable + 4 + 2 * field, 2);
  return off ? table + off : 0;
}
size_t root_table(const std::vector<uint8_t>& b) { return read_u32(b, 0); }
size_t config_table(const std::vector<uint8_t>& b) {
  size_t at = field_address(b, root_table(b), 2);  // Policy.config
  return at + read_u32(b, at);
}
size_t architecture_table(const std::vector<uint8_t>& b) {
  size_t at = field_address(b, config_table(b), 15);  // NetworkConfig.architecture
  return at + read_u32(b, at);
}

// A transformer file as format 1.x writers wrote it: the transformer's settings in
// NetworkConfig's own fields, no architecture union (schemas/policy.fbs, "1.x").
std::vector<uint8_t> legacy_bytes(const NetworkConfig& c, const std::vector<TensorData>& tensors,
                                  uint16_t minor) {
  namespace fb = amorph::schema;
  flatbuffers::FlatBufferBuilder fbb;
  fbb.ForceDefaults(true);
  uint32_t crc = 0;
  std::vector<flatbuffers::Offset<fb::Tensor>> offsets;
  for (const TensorData& t : tensors) {
    fbb.ForceVectorAlignment(t.data.size(), sizeof(float), 64);
    auto data = fbb.CreateVector(t.data);
    auto shape = fbb.CreateVector(t.shape);
    auto name = fbb.CreateString(t.name);
    offsets.push_back(fb::CreateTensor(fbb, name, shape, data));
    crc = crc32(t.data.data(), t.data.size() * sizeof(float), crc);
  }
  auto tensor_vector = fbb.CreateVector(offsets);
  const TransformerConfig& t = c.transformer();
  auto config = fb::CreateNetworkConfig(
      fbb, c.features_per_token, fbb.CreateString(c.token_layout), t.d_model, t.heads, t.ff_dim,
      t.layers, c.outputs_per_token, t.encoder_scale,
      t.norm_placement == NormPlacement::kPreNorm ? fb::NormPlacement::PreNorm
                                                  : fb::NormPlacement::PostNorm,
      t.final_norm, t.condition_decoder,
      c.output_squash == OutputSquash::kTanh ? fb::OutputSquash::Tanh : fb::OutputSquash::Identity,
      c.output_scale, t.layer_norm_eps);
  fb::PolicyBuilder root(fbb);
  root.add_format_major(1);
  root.add_format_minor(minor);
  root.add_config(config);
  root.add_tensors(tensor_vector);
  root.add_weights_crc32(crc);
  if (minor >= 1) root.add_file_crc32(0);
  fb::FinishPolicyBuffer(fbb, root.Finish());
  std::vector<uint8_t> bytes(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
  if (minor >= 1) stamp_file_crc32(bytes);
  return bytes;
}
// Overwrites a field and, unless told not to, stamps the whole-file CRC again, so that the check
// under test is the one that sees the change.
template <typename T>
void patch(std::vector<uint8_t>& b, size_t table, int field, T value, bool restamp = true) {
  size_t at = field_address(b, table, field);
  ASSERT_NE(at, 0u) << "field " << field << " is not stored";
  std::memcpy(b.data() + at, &value, sizeof(T));
  if (restamp) {
    ASSERT_TRUE(stamp_file_crc32(b));
  }
}

TEST(PolicyFile, RoundTripKeepsEverything) {
  NetworkConfig c = testing::paper_actor_config();
  c.transformer().norm_placement = NormPlacement::kPreNorm;
  c.output_scale = 0.5f;
  c.transformer().layer_norm_eps = 1e-6f;
  auto tensors = testing::random_tensors(c, 9);
  PolicyMetadata m;
  m.role = "actor";
  m.trained_on = {"walker_2_main", "walker_7_main"};
  m.training_steps = 123456789012ull;
  m.created_utc = "2026-12-13T00:00:00Z";
  m.program_version = "amorph test";
  m.notes = "round trip";
  auto bytes = serialize_policy(c, m, tensors);
  LoadResult r = load(bytes);
  ASSERT_TRUE(r.ok()) << r.message;
  const Policy& p = *r.policy;
  EXPECT_EQ(p.format_major(), kFormatMajor);
  EXPECT_EQ(p.config().features_per_token, 19);
  EXPECT_EQ(p.config().token_layout, "smp-limb-19");
  EXPECT_EQ(p.config().transformer().norm_placement, NormPlacement::kPreNorm);
  EXPECT_TRUE(p.config().transformer().final_norm);
  EXPECT_TRUE(p.config().transformer().condition_decoder);
  EXPECT_EQ(p.config().output_squash, OutputSquash::kTanh);
  EXPECT_FLOAT_EQ(p.config().output_scale, 0.5f);
  EXPECT_FLOAT_EQ(p.config().transformer().layer_norm_eps, 1e-6f);
  EXPECT_FLOAT_EQ(p.config().transformer().encoder_scale, std::sqrt(128.0f));
  EXPECT_EQ(p.metadata().trained_on, m.trained_on);
  EXPECT_EQ(p.metadata().training_steps, m.training_steps);
  EXPECT_EQ(p.metadata().notes, m.notes);
  EXPECT_EQ(p.config().parameter_count(), 400404);  // docs/reference.md §1.4
  ASSERT_EQ(p.tensors().size(), tensors.size());
  uint32_t crc = 0;
  for (size_t i = 0; i < tensors.size(); ++i) {
    const TensorView& t = p.tensors()[i];
    EXPECT_EQ(t.name, tensors[i].name);
    EXPECT_EQ(t.shape, tensors[i].shape);
    ASSERT_EQ(t.data.size(), tensors[i].data.size());
    EXPECT_EQ(std::memcmp(t.data.data(), tensors[i].data.data(), t.data.size_bytes()), 0);
    // Usable in place: 64-byte aligned relative to the buffer start.
    EXPECT_EQ(reinterpret_cast<uintptr_t>(t.data.data()) % 64, 0u) << t.name;
    crc = crc32(tensors[i].data.data(), tensors[i].data.size() * 4, crc);
  }
  EXPECT_EQ(p.weights_crc32(), crc);
}

TEST(PolicyFile, Crc32MatchesTheStandardCheckValue) {
  // The CRC-32/ISO-HDLC check value (zlib.crc32(b"123456789")).
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32("6789", 4, crc32("12345", 5)), 0xCBF43926u);
}

TEST(PolicyFile, TruncationAtEveryOffsetIsRefused) {
  auto bytes = testing::random_policy_bytes(small_config(), 1);
  for (size_t n = 0; n < bytes.size(); ++n) {
    LoadResult r = Policy::load_buffer(bytes.data(), n);
    ASSERT_FALSE(r.ok()) << "accepted a file truncated to " << n << " of " << bytes.size();
    ASSERT_FALSE(r.message.empty());
    ASSERT_NE(r.error, LoadError::kNone);
  }
}

TEST(PolicyFile, TruncatedPaperSizedFileIsRefused) {
  auto bytes = testing::random_policy_bytes(testing::paper_actor_config(), 1);
  for (size_t n = 0; n < bytes.size(); n += 4099) ASSERT_FALSE(Policy::load_buffer(bytes.data(), n).ok());
  ASSERT_FALSE(Policy::load_buffer(bytes.data(), bytes.size() - 1).ok());
}

TEST(PolicyFile, EveryFlippedBitIsRefused) {
  const NetworkConfig c = small_config();
  auto tensors = testing::random_tensors(c, 2);
  auto bytes = serialize_policy(c, {}, tensors);
  LoadResult good = load(bytes);
  ASSERT_TRUE(good.ok());
  // Where the weights live: a flip there must always be caught (by the checksum).
  std::vector<bool> is_weight(bytes.size(), false);
  // Offsets of tensor data within the file: search for each tensor's bytes.
  for (const TensorData& t : tensors) {
    const auto* first = reinterpret_cast<const uint8_t*>(t.data.data());
    auto it = std::search(bytes.begin(), bytes.end(), first, first + t.data.size() * 4);
    ASSERT_NE(it, bytes.end());
    std::fill(is_weight.begin() + (it - bytes.begin()),
              is_weight.begin() + (it - bytes.begin()) + t.data.size() * 4, true);
  }
  int refused = 0, accepted = 0;
  for (size_t i = 0; i < bytes.size(); ++i) {
    for (uint8_t mask : {uint8_t{0x01}, uint8_t{0x80}}) {
      auto flipped = bytes;
      flipped[i] ^= mask;
      LoadResult r = load(flipped);
      if (!r.ok()) {
        ++refused;
        ASSERT_FALSE(r.message.empty());
        continue;
      }
      ++accepted;
      ADD_FAILURE() << "a flipped bit at byte " << i << (is_weight[i] ? " (weights)" : "")
                    << " was accepted";
    }
  }
  // The whole-file CRC sees every flip: in the weights, the configuration, the tensor names and
  // shapes, the metadata, the padding.
  EXPECT_EQ(accepted, 0);
  EXPECT_EQ(refused, static_cast<int>(2 * bytes.size()));
}

TEST(PolicyFile, ForeignAndRandomFilesAreRefused) {
  std::mt19937 rng(5);
  for (size_t size : {0, 1, 7, 8, 64, 4096, 100000}) {
    std::vector<uint8_t> junk(size);
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    LoadResult r = load(junk);
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.message.empty());
  }
  // Random bytes behind the right identifier must reach the verifier and be refused there.
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<uint8_t> junk(64 + rng() % 4096);
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    std::memcpy(junk.data() + 4, "AMPH", 4);
    LoadResult r = load(junk);
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.message.empty());
  }
  const char png[] = "\x89PNG\r\n\x1a\n\0\0\0\rIHDR";
  std::vector<uint8_t> p(png, png + sizeof png);
  LoadResult r = load(p);
  EXPECT_EQ(r.error, LoadError::kNotAPolicyFile);
  EXPECT_NE(r.message.find("not an amorph policy file"), std::string::npos) << r.message;
  // This test's own executable, a directory, a missing file.
  EXPECT_EQ(Policy::load_file("/proc/self/exe").error, LoadError::kNotAPolicyFile);
  EXPECT_FALSE(Policy::load_file("/").ok());
  LoadResult missing = Policy::load_file("/nonexistent/policy.amorph");
  EXPECT_EQ(missing.error, LoadError::kFileUnreadable);
  EXPECT_NE(missing.message.find("/nonexistent/policy.amorph"), std::string::npos);
}

TEST(PolicyFile, NewerMajorVersionIsRefused) {
  auto bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint16_t>(bytes, root_table(bytes), 0, 3);  // Policy.format_major
  LoadResult r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kUnsupportedVersion);
  EXPECT_NE(r.message.find("3.0"), std::string::npos) << r.message;
  // A newer minor version is readable.
  bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint16_t>(bytes, root_table(bytes), 1, 7);
  LoadResult newer_minor = load(bytes);
  ASSERT_TRUE(newer_minor.ok()) << newer_minor.message;
  EXPECT_EQ(newer_minor.policy->format_minor(), 7);
}

TEST(PolicyFile, FormatOneOneFilesLoadAsTheTransformerTheyAre) {
  const NetworkConfig c = small_config();
  const auto tensors = testing::random_tensors(c, 5);
  const auto old_bytes = legacy_bytes(c, tensors, 1);
  LoadResult old = load(old_bytes);
  ASSERT_TRUE(old.ok()) << old.message;
  EXPECT_EQ(old.policy->format_major(), 1);
  EXPECT_EQ(old.policy->format_minor(), 1);
  const TransformerConfig& t = old.policy->config().transformer();
  EXPECT_EQ(t.d_model, 16);
  EXPECT_EQ(t.layers, 2);
  EXPECT_TRUE(t.condition_decoder);
  // The same network as the current format's file: the same actions, bit for bit.
  const auto new_bytes = serialize_policy(c, {}, tensors);
  LoadResult current = load(new_bytes);
  ASSERT_TRUE(current.ok()) << current.message;
  EXPECT_EQ(current.policy->format_major(), kFormatMajor);
  auto tokens = testing::random_tokens(5, c.features_per_token, 2);
  std::vector<float> a(5), b(5);
  auto sa = Session::create(old.policy, 5), sb = Session::create(current.policy, 5);
  ASSERT_EQ(sa.session->act(tokens.data(), 5, a.data()), ActStatus::kOk);
  ASSERT_EQ(sb.session->act(tokens.data(), 5, b.data()), ActStatus::kOk);
  EXPECT_EQ(a, b);
}

TEST(PolicyFile, FormatOneZeroIsRefusedWithTheWayToUpgradeIt) {
  auto bytes = legacy_bytes(small_config(), testing::random_tensors(small_config(), 1), 0);
  LoadResult r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kUnsupportedVersion);
  EXPECT_NE(r.message.find("amorph upgrade"), std::string::npos) << r.message;
  LoadOptions legacy;
  legacy.allow_weights_only_checksum = true;
  r = Policy::load_buffer(bytes.data(), bytes.size(), legacy);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.policy->file_crc32(), 0u);  // not checked, not reported
  // The weights' own CRC is still checked for a 1.0 file.
  patch<uint32_t>(bytes, root_table(bytes), 4, 0x12345678u, /*restamp=*/false);
  EXPECT_EQ(Policy::load_buffer(bytes.data(), bytes.size(), legacy).error,
            LoadError::kChecksumMismatch);
}

TEST(PolicyFile, BadConfigurationsAreRefused) {
  struct Case {
    int field;
    uint32_t value;
    const char* expect;
  };
  // NetworkConfig fields 0 features, 6 outputs; TransformerConfig fields (+100 here) 0 d_model,
  // 1 heads, 2 ff_dim, 3 layers.
  const Case cases[] = {{101, 3, "heads"},    {101, 0, "heads"},  {100, 0, "d_model"},
                        {0, 0, "features"},   {102, 0, "ff_dim"}, {103, 1000, "layers"},
                        {6, 0, "outputs"},    {100, 99999, "d_model"}};
  auto table_of = [](const std::vector<uint8_t>& bytes, int field) {
    return field >= 100 ? architecture_table(bytes) : config_table(bytes);
  };
  for (const Case& k : cases) {
    auto bytes = testing::random_policy_bytes(small_config(), 1);
    patch<uint32_t>(bytes, table_of(bytes, k.field), k.field % 100, k.value);
    LoadResult r = load(bytes);
    EXPECT_EQ(r.error, LoadError::kBadConfig) << k.expect << ": " << r.message;
    EXPECT_NE(r.message.find(k.expect), std::string::npos) << r.message;
  }
  auto bytes = testing::random_policy_bytes(small_config(), 1);
  patch<int8_t>(bytes, config_table(bytes), 11, 9);  // output_squash
  EXPECT_EQ(load(bytes).error, LoadError::kBadConfig);
  // Finite but absurd scales and eps (104 encoder_scale, 12 output_scale, 108 eps).
  const struct {
    int field;
    float value;
    const char* name;
  } floats[] = {{104, NAN, "encoder_scale"},     {104, 0.0f, "encoder_scale"},
                {104, -8.0f, "encoder_scale"},   {104, 1e4f, "encoder_scale"},
                {12, 0.0f, "output_scale"},      {12, -1.0f, "output_scale"},
                {12, 3e38f, "output_scale"},     {12, INFINITY, "output_scale"},
                {108, 1e30f, "layer_norm_eps"},  {108, 0.0f, "layer_norm_eps"}};
  for (const auto& f : floats) {
    bytes = testing::random_policy_bytes(small_config(), 1);
    patch<float>(bytes, table_of(bytes, f.field), f.field % 100, f.value);
    const LoadResult bad = load(bytes);
    EXPECT_EQ(bad.error, LoadError::kBadConfig) << f.name << " = " << f.value;
    EXPECT_NE(bad.message.find(f.name), std::string::npos) << bad.message;
  }
  // A consistent change of layers that the tensors do not follow: a missing tensor.
  bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint32_t>(bytes, architecture_table(bytes), 3, 3);
  LoadResult r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kMissingTensor);
  EXPECT_NE(r.message.find("layers.2."), std::string::npos) << r.message;
  // Claiming more features than the encoder has: a shape mismatch naming the tensor.
  bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint32_t>(bytes, config_table(bytes), 0, 20);
  r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kShapeMismatch);
  EXPECT_NE(r.message.find("encoder.weight"), std::string::npos) << r.message;
}

TEST(PolicyFile, TensorSetProblemsAreNamed) {
  const NetworkConfig c = small_config();
  auto base = testing::random_tensors(c, 4);
  auto expect_error = [&](std::vector<TensorData> t, LoadError e, const std::string& needle) {
    auto bytes = serialize_policy(c, {}, t);
    LoadResult r = load(bytes);
    EXPECT_EQ(r.error, e) << r.message;
    EXPECT_NE(r.message.find(needle), std::string::npos) << r.message;
  };
  auto t = base;
  t.erase(t.begin() + 3);
  expect_error(t, LoadError::kMissingTensor, base[3].name);
  t = base;
  t.push_back({"layers.0.extra", {2}, {1, 2}});
  expect_error(t, LoadError::kUnexpectedTensor, "layers.0.extra");
  t = base;
  t.push_back(base[5]);
  expect_error(t, LoadError::kUnexpectedTensor, base[5].name);
  t = base;
  t[0].shape = {19, 16};  // transposed encoder weight
  expect_error(t, LoadError::kShapeMismatch, "encoder.weight");
  t = base;
  t[1].data.pop_back();  // encoder.bias one float short of its shape
  expect_error(t, LoadError::kShapeMismatch, "encoder.bias");
  t = base;
  t[4].data[7] = NAN;  // the CRC is computed over the NaN, so only the finiteness check sees it
  expect_error(t, LoadError::kNonFiniteWeight, base[4].name);
  t = base;
  t[4].data[7] = INFINITY;
  expect_error(t, LoadError::kNonFiniteWeight, "element 7");
}

TEST(PolicyFile, ChecksumMismatchIsDetected) {
  auto bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint32_t>(bytes, root_table(bytes), 4, 0x12345678u);  // weights_crc32, file CRC stamped
  LoadResult r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kChecksumMismatch);
  EXPECT_NE(r.message.find("weights checksum mismatch: stored crc32 0x12345678"),
            std::string::npos)
      << r.message;
  // Two heads made 4 (a valid configuration) without stamping the file's CRC again.
  bytes = testing::random_policy_bytes(small_config(), 1);
  patch<uint32_t>(bytes, architecture_table(bytes), 1, 4u, /*restamp=*/false);
  r = load(bytes);
  EXPECT_EQ(r.error, LoadError::kChecksumMismatch);
  EXPECT_NE(r.message.find("file checksum mismatch"), std::string::npos) << r.message;
}

TEST(PolicyFile, FilesAreReadBoundedWithoutBlocking) {
  const std::string dir = ::testing::TempDir();
  // A FIFO with no writer: open() would block forever without O_NONBLOCK.
  const std::string fifo = dir + "/amorph_policy_fifo." + std::to_string(::getpid());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const auto start = std::chrono::steady_clock::now();
  LoadResult r = Policy::load_file(fifo);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(r.error, LoadError::kFileUnreadable);
  EXPECT_NE(r.message.find("not a regular file"), std::string::npos) << r.message;
  ::unlink(fifo.c_str());
  // A sparse 3 GiB file: refused on its size before a byte is read.
  const std::string big = dir + "/amorph_policy_big." + std::to_string(::getpid());
  {
    std::ofstream out(big, std::ios::binary);
    out.write("\x10\0\0\0AMPH", 8);
  }
  ASSERT_EQ(::truncate(big.c_str(), off_t{3} << 30), 0);
  r = Policy::load_file(big);
  EXPECT_EQ(r.error, LoadError::kCorrupt);
  EXPECT_NE(r.message.find("over the limit"), std::string::npos) << r.message;
  ::unlink(big.c_str());
  // A file name with control characters is shown escaped.
  r = Policy::load_file(dir + "/no\x1b[31mfile");
  EXPECT_EQ(r.message.find('\x1b'), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("\\x1b"), std::string::npos) << r.message;
}

TEST(PolicyFile, WriteFileIsAtomicAndReadable) {
  auto bytes = testing::random_policy_bytes(small_config(), 1);
  const std::string path = ::testing::TempDir() + "/amorph_write_test.amorph";
  std::string error;
  ASSERT_TRUE(write_policy_file(path, bytes, &error)) << error;
  EXPECT_TRUE(Policy::load_file(path).ok());
  EXPECT_FALSE(write_policy_file("/nonexistent/dir/x.amorph", bytes, &error));
  EXPECT_NE(error.find("/nonexistent/dir"), std::string::npos);
}

}  // namespace
}  // namespace amorph
