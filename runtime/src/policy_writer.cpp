#include "amorph/policy_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "policy_generated.h"

namespace amorph {

namespace fb = amorph::schema;

std::vector<TensorData> expected_tensors(const NetworkConfig& c) {
  const uint32_t F = c.features_per_token, D = c.d_model, FF = c.ff_dim,
                 O = c.outputs_per_token;
  std::vector<TensorData> t;
  auto add = [&](std::string name, std::vector<uint32_t> shape) {
    t.push_back(TensorData{std::move(name), std::move(shape), {}});
  };
  add("encoder.weight", {D, F});
  add("encoder.bias", {D});
  for (int i = 0; i < c.layers; ++i) {
    const std::string p = "layers." + std::to_string(i) + ".";
    add(p + "in_proj_weight", {3 * D, D});
    add(p + "in_proj_bias", {3 * D});
    add(p + "out_proj_weight", {D, D});
    add(p + "out_proj_bias", {D});
    add(p + "linear1_weight", {FF, D});
    add(p + "linear1_bias", {FF});
    add(p + "linear2_weight", {D, FF});
    add(p + "linear2_bias", {D});
    add(p + "norm1_weight", {D});
    add(p + "norm1_bias", {D});
    add(p + "norm2_weight", {D});
    add(p + "norm2_bias", {D});
  }
  if (c.final_norm) {
    add("final_norm.weight", {D});
    add("final_norm.bias", {D});
  }
  add("decoder.weight", {O, static_cast<uint32_t>(c.decoder_inputs())});
  add("decoder.bias", {O});
  return t;
}

std::vector<uint8_t> serialize_policy(const NetworkConfig& c, const PolicyMetadata& m,
                                      const std::vector<TensorData>& tensors) {
  flatbuffers::FlatBufferBuilder fbb(1 << 20);
  fbb.ForceDefaults(true);  // every field explicit in the file, defaults included
  uint32_t crc = 0;
  std::vector<flatbuffers::Offset<fb::Tensor>> tensor_offsets;
  for (const TensorData& t : tensors) {
    // force_align on the schema field is honoured only by Create*Direct; align explicitly.
    fbb.ForceVectorAlignment(t.data.size(), sizeof(float), 64);
    auto data = fbb.CreateVector(t.data);
    auto shape = fbb.CreateVector(t.shape);
    auto name = fbb.CreateString(t.name);
    tensor_offsets.push_back(fb::CreateTensor(fbb, name, shape, data));
    crc = crc32(t.data.data(), t.data.size() * sizeof(float), crc);
  }
  auto tensor_vector = fbb.CreateVector(tensor_offsets);
  auto layout = fbb.CreateString(c.token_layout);
  auto config = fb::CreateNetworkConfig(
      fbb, static_cast<uint32_t>(c.features_per_token), layout, static_cast<uint32_t>(c.d_model),
      static_cast<uint32_t>(c.heads), static_cast<uint32_t>(c.ff_dim),
      static_cast<uint32_t>(c.layers), static_cast<uint32_t>(c.outputs_per_token),
      c.encoder_scale,
      c.norm_placement == NormPlacement::kPreNorm ? fb::NormPlacement::PreNorm
                                                  : fb::NormPlacement::PostNorm,
      c.final_norm, c.condition_decoder,
      c.output_squash == OutputSquash::kTanh ? fb::OutputSquash::Tanh
                                             : fb::OutputSquash::Identity,
      c.output_scale, c.layer_norm_eps);
  std::vector<flatbuffers::Offset<flatbuffers::String>> trained_on;
  for (const std::string& s : m.trained_on) trained_on.push_back(fbb.CreateString(s));
  auto metadata = fb::CreateMetadataDirect(fbb, m.role.c_str(), &trained_on, m.training_steps,
                                           m.created_utc.c_str(), m.program_version.c_str(),
                                           m.notes.c_str());
  auto root = fb::CreatePolicy(fbb, kFormatMajor, kFormatMinor, config, tensor_vector, crc,
                               metadata, /*file_crc32=*/0);
  fb::FinishPolicyBuffer(fbb, root);
  std::vector<uint8_t> bytes(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
  stamp_file_crc32(bytes);  // cannot fail: the buffer was just built with the field forced
  return bytes;
}

uint32_t file_crc32_skipping(const uint8_t* bytes, size_t size, size_t skip) noexcept {
  static constexpr uint8_t kZeros[sizeof(uint32_t)] = {};
  uint32_t crc = crc32(bytes, skip);
  crc = crc32(kZeros, sizeof kZeros, crc);
  return crc32(bytes + skip + sizeof kZeros, size - skip - sizeof kZeros, crc);
}

bool stamp_file_crc32(std::vector<uint8_t>& bytes) {
  flatbuffers::Verifier verifier(bytes.data(), bytes.size(), 64, 1000000);
  if (!fb::VerifyPolicyBuffer(verifier)) return false;
  const auto* table = reinterpret_cast<const flatbuffers::Table*>(fb::GetPolicy(bytes.data()));
  const uint8_t* field = table->GetAddressOf(fb::Policy::VT_FILE_CRC32);
  if (field == nullptr) return false;
  const size_t at = static_cast<size_t>(field - bytes.data());
  const uint32_t crc = file_crc32_skipping(bytes.data(), bytes.size(), at);
  flatbuffers::WriteScalar(bytes.data() + at, crc);
  return true;
}

bool write_policy_file(const std::string& path, const std::vector<uint8_t>& bytes,
                       std::string* error) {
  // Durable and atomic: a temporary file in the same directory, fsync, rename, fsync of the
  // directory. A reader sees the old file or the new one, never a torn one, even after a crash.
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  auto fail = [&](const std::string& what) {
    if (error) *error = what + ": " + std::strerror(errno);
    std::remove(tmp.c_str());
    return false;
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return fail("cannot write '" + tmp + "'");
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ::close(fd);
      return fail("cannot write '" + tmp + "'");
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    ::close(fd);
    return fail("cannot fsync '" + tmp + "'");
  }
  ::close(fd);
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    return fail("cannot rename '" + tmp + "' to '" + path + "'");
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash + 1);
  if (const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

}  // namespace amorph
