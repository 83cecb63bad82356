#include "amorph/policy_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "network.h"
#include "policy_generated.h"

namespace amorph {

namespace fb = amorph::schema;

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
  const detail::ArchitectureTable architecture = detail::write_architecture(fbb, c);
  // Field by field: the 1.x transformer fields are left out (the architecture table holds them).
  fb::NetworkConfigBuilder config_builder(fbb);
  config_builder.add_features_per_token(static_cast<uint32_t>(c.features_per_token));
  config_builder.add_token_layout(layout);
  config_builder.add_outputs_per_token(static_cast<uint32_t>(c.outputs_per_token));
  config_builder.add_output_squash(c.output_squash == OutputSquash::kTanh
                                       ? fb::OutputSquash::Tanh
                                       : fb::OutputSquash::Identity);
  config_builder.add_output_scale(c.output_scale);
  config_builder.add_architecture_type(architecture.type);
  config_builder.add_architecture(architecture.offset);
  auto config = config_builder.Finish();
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
