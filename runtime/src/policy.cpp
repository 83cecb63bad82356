// Loading and verifying policy files. Every check the hot path relies on happens here.
#include "amorph/policy.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "amorph/policy_writer.h"
#include "kernels.h"
#include "policy_generated.h"

namespace amorph {

namespace fb = amorph::schema;
using detail::EncoderLayerWeights;
using detail::LinearLayer;

PackedWeights::~PackedWeights() {
  for (float* p : owned) detail::aligned_free_floats(p);
}

double NetworkConfig::flops(int n) const {
  const double D = d_model, F = features_per_token, FF = ff_dim, O = outputs_per_token;
  const double per_layer = n * (2 * D * 3 * D + 2 * D * D + 2 * D * FF + 2 * FF * D) +
                           2.0 * 2.0 * n * n * D;  // QKᵀ and PV
  return n * 2 * F * D + layers * per_layer + n * 2 * decoder_inputs() * O;
}

int64_t NetworkConfig::parameter_count() const {
  int64_t n = 0;
  for (const TensorData& t : expected_tensors(*this)) {
    int64_t size = 1;
    for (uint32_t d : t.shape) size *= d;
    n += size;
  }
  return n;
}

Policy::Policy() : file_copy_(nullptr, detail::aligned_free_floats) {}
Policy::~Policy() = default;

const TensorView* Policy::find_tensor(std::string_view name) const {
  for (const TensorView& t : tensors_)
    if (t.name == name) return &t;
  return nullptr;
}

const char* Policy::kernel_name() const { return packed_->kernels->name; }

namespace {

LoadResult fail(LoadError error, std::string message) {
  LoadResult r;
  r.error = error;
  r.message = std::move(message);
  return r;
}

std::string shape_string(const std::vector<uint32_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? " x " : "") + std::to_string(shape[i]);
  return s + ")";
}

}  // namespace

std::string validate_config(const NetworkConfig& c) {
  auto bad = [](const char* field, long long value, const char* rule) {
    return std::string(field) + " = " + std::to_string(value) + ": " + rule;
  };
  if (c.features_per_token < 1 || c.features_per_token > 1024)
    return bad("features_per_token", c.features_per_token, "must be in 1..1024");
  if (c.d_model < 1 || c.d_model > 4096) return bad("d_model", c.d_model, "must be in 1..4096");
  if (c.heads < 1 || c.heads > c.d_model || c.d_model % c.heads != 0)
    return bad("heads", c.heads, "must divide d_model");
  if (c.ff_dim < 1 || c.ff_dim > 16384) return bad("ff_dim", c.ff_dim, "must be in 1..16384");
  if (c.layers < 0 || c.layers > 64) return bad("layers", c.layers, "must be in 0..64");
  if (c.outputs_per_token < 1 || c.outputs_per_token > 1024)
    return bad("outputs_per_token", c.outputs_per_token, "must be in 1..1024");
  if (!std::isfinite(c.encoder_scale)) return "encoder_scale is not finite";
  if (!std::isfinite(c.output_scale)) return "output_scale is not finite";
  if (!(c.layer_norm_eps > 0.0f) || !std::isfinite(c.layer_norm_eps))
    return "layer_norm_eps must be a finite number > 0";
  return "";
}

// Builds a Policy from bytes already known to be a verified AMPH flatbuffer.
struct PolicyLoader {
  static LoadResult load(const void* data, size_t size, const LoadOptions& options);
  static void pack(Policy& policy, const detail::KernelSet& kernels);
};

LoadResult PolicyLoader::load(const void* data, size_t size, const LoadOptions& options) {
  if (data == nullptr || size < 8)
    return fail(LoadError::kNotAPolicyFile,
                "the buffer is " + std::to_string(size) + " bytes, too short to be a policy file");
  if (!fb::PolicyBufferHasIdentifier(data)) {
    std::string id(static_cast<const char*>(data) + 4, 4);
    for (char& ch : id)
      if (ch < 32 || ch > 126) ch = '?';
    return fail(LoadError::kNotAPolicyFile,
                "file identifier is '" + id + "', expected '" + fb::PolicyIdentifier() +
                    "': this is not an amorph policy file");
  }
  if (size > (size_t{1} << 31))
    return fail(LoadError::kCorrupt, "the buffer is larger than 2 GiB");

  std::shared_ptr<Policy> policy(new Policy());
  // Tensors are aligned relative to the buffer start, so the copy starts on a 64-byte boundary.
  policy->file_copy_.reset(detail::aligned_alloc_floats((size + 3) / 4));
  auto* bytes = reinterpret_cast<uint8_t*>(policy->file_copy_.get());
  std::memcpy(bytes, data, size);
  policy->file_size_ = size;

  flatbuffers::Verifier verifier(bytes, size, /*max_depth=*/64, /*max_tables=*/1000000);
  if (!fb::VerifyPolicyBuffer(verifier))
    return fail(LoadError::kCorrupt,
                "the flatbuffers verifier refused the file (truncated or corrupted)");
  const fb::Policy* root = fb::GetPolicy(bytes);

  policy->format_major_ = root->format_major();
  policy->format_minor_ = root->format_minor();
  if (root->format_major() == 0 || root->format_major() > kFormatMajor)
    return fail(LoadError::kUnsupportedVersion,
                "format version " + std::to_string(root->format_major()) + "." +
                    std::to_string(root->format_minor()) + " is not supported (this reader: " +
                    std::to_string(kFormatMajor) + ".x)");

  const fb::NetworkConfig* fc = root->config();
  NetworkConfig& c = policy->config_;
  auto as_int = [](uint32_t v) { return v > 1000000u ? -1 : static_cast<int>(v); };
  c.features_per_token = as_int(fc->features_per_token());
  c.token_layout = fc->token_layout() ? fc->token_layout()->str() : "";
  c.d_model = as_int(fc->d_model());
  c.heads = as_int(fc->heads());
  c.ff_dim = as_int(fc->ff_dim());
  c.layers = as_int(fc->layers());
  c.outputs_per_token = as_int(fc->outputs_per_token());
  c.encoder_scale = fc->encoder_scale();
  switch (fc->norm_placement()) {
    case fb::NormPlacement::PostNorm: c.norm_placement = NormPlacement::kPostNorm; break;
    case fb::NormPlacement::PreNorm: c.norm_placement = NormPlacement::kPreNorm; break;
    default:
      return fail(LoadError::kBadConfig,
                  "norm_placement = " + std::to_string(static_cast<int>(fc->norm_placement())) +
                      " is unknown");
  }
  c.final_norm = fc->final_norm();
  c.condition_decoder = fc->condition_decoder();
  switch (fc->output_squash()) {
    case fb::OutputSquash::Identity: c.output_squash = OutputSquash::kIdentity; break;
    case fb::OutputSquash::Tanh: c.output_squash = OutputSquash::kTanh; break;
    default:
      return fail(LoadError::kBadConfig,
                  "output_squash = " + std::to_string(static_cast<int>(fc->output_squash())) +
                      " is unknown");
  }
  c.output_scale = fc->output_scale();
  c.layer_norm_eps = fc->layer_norm_eps();
  if (std::string why = validate_config(c); !why.empty())
    return fail(LoadError::kBadConfig, "bad network configuration: " + why);

  if (const fb::Metadata* m = root->metadata()) {
    PolicyMetadata& md = policy->metadata_;
    if (m->role()) md.role = m->role()->str();
    if (m->trained_on())
      for (const auto* s : *m->trained_on()) md.trained_on.push_back(s ? s->str() : "");
    md.training_steps = m->training_steps();
    if (m->created_utc()) md.created_utc = m->created_utc()->str();
    if (m->program_version()) md.program_version = m->program_version()->str();
    if (m->notes()) md.notes = m->notes()->str();
  }

  // Tensors: exactly the expected set, each with the expected shape, aligned, finite.
  std::map<std::string, std::vector<uint32_t>> expected;
  for (const TensorData& t : expected_tensors(c)) expected[t.name] = t.shape;
  uint32_t crc = 0;
  for (const fb::Tensor* ft : *root->tensors()) {
    TensorView view;
    view.name = ft->name()->str();
    view.shape.assign(ft->shape()->begin(), ft->shape()->end());
    view.data = std::span<const float>(ft->data()->data(), ft->data()->size());
    if (policy->find_tensor(view.name))
      return fail(LoadError::kUnexpectedTensor, "tensor '" + view.name + "' appears twice");
    auto it = expected.find(view.name);
    if (it == expected.end())
      return fail(LoadError::kUnexpectedTensor,
                  "tensor '" + view.name + "' is not part of this network configuration");
    if (view.shape != it->second)
      return fail(LoadError::kShapeMismatch, "tensor '" + view.name + "' has shape " +
                                                 shape_string(view.shape) + ", expected " +
                                                 shape_string(it->second));
    size_t count = 1;
    for (uint32_t d : view.shape) count *= d;
    if (view.data.size() != count)
      return fail(LoadError::kShapeMismatch, "tensor '" + view.name + "' holds " +
                                                 std::to_string(view.data.size()) +
                                                 " floats, its shape " + shape_string(view.shape) +
                                                 " needs " + std::to_string(count));
    if ((reinterpret_cast<const uint8_t*>(view.data.data()) - bytes) % 64 != 0)
      return fail(LoadError::kMisalignedTensor,
                  "tensor '" + view.name + "' data is not 64-byte aligned in the file");
    crc = crc32(view.data.data(), view.data.size_bytes(), crc);
    policy->tensors_.push_back(std::move(view));
  }
  for (const auto& [name, shape] : expected)
    if (!policy->find_tensor(name))
      return fail(LoadError::kMissingTensor,
                  "tensor '" + name + "' " + shape_string(shape) + " is missing");
  policy->weights_crc32_ = root->weights_crc32();
  if (crc != root->weights_crc32()) {
    std::ostringstream msg;
    msg << std::hex << "weights checksum mismatch: stored crc32 0x" << root->weights_crc32()
        << ", computed 0x" << crc << " (the weights are corrupted)";
    return fail(LoadError::kChecksumMismatch, msg.str());
  }
  for (const TensorView& t : policy->tensors_)
    for (size_t i = 0; i < t.data.size(); ++i)
      if (!std::isfinite(t.data[i]))
        return fail(LoadError::kNonFiniteWeight, "tensor '" + t.name + "' element " +
                                                     std::to_string(i) + " is not finite");

  std::string kernel_error;
  const detail::KernelSet* kernels = detail::select_kernels(options.kernels, &kernel_error);
  if (!kernels) return fail(LoadError::kBadArgument, kernel_error);
  pack(*policy, *kernels);

  LoadResult result;
  result.policy = std::move(policy);
  return result;
}

void PolicyLoader::pack(Policy& policy, const detail::KernelSet& kernels) {
  auto packed = std::make_unique<PackedWeights>();
  packed->kernels = &kernels;
  auto data = [&](const std::string& name) { return policy.find_tensor(name)->data.data(); };
  auto linear = [&](const std::string& prefix, const std::string& w, const std::string& b) {
    const TensorView* weight = policy.find_tensor(prefix + w);
    LinearLayer layer;
    layer.out = static_cast<int>(weight->shape[0]);
    layer.in = static_cast<int>(weight->shape[1]);
    layer.weight = weight->data.data();
    layer.bias = data(prefix + b);
    return layer;
  };
  const NetworkConfig& c = policy.config_;
  packed->encoder = linear("encoder.", "weight", "bias");
  packed->encoder.scale = c.encoder_scale;
  for (int i = 0; i < c.layers; ++i) {
    const std::string p = "layers." + std::to_string(i) + ".";
    EncoderLayerWeights l;
    l.in_proj = linear(p, "in_proj_weight", "in_proj_bias");
    l.out_proj = linear(p, "out_proj_weight", "out_proj_bias");
    l.linear1 = linear(p, "linear1_weight", "linear1_bias");
    l.linear2 = linear(p, "linear2_weight", "linear2_bias");
    l.norm1_weight = data(p + "norm1_weight");
    l.norm1_bias = data(p + "norm1_bias");
    l.norm2_weight = data(p + "norm2_weight");
    l.norm2_bias = data(p + "norm2_bias");
    packed->layers.push_back(l);
  }
  if (c.final_norm) {
    packed->final_norm_weight = data("final_norm.weight");
    packed->final_norm_bias = data("final_norm.bias");
  }
  packed->decoder = linear("decoder.", "weight", "bias");

  // The packed forms in one block, in the order a call uses them (PackedWeights says why).
  std::vector<LinearLayer*> order{&packed->encoder};
  for (EncoderLayerWeights& l : packed->layers)
    for (LinearLayer* layer : {&l.in_proj, &l.out_proj, &l.linear1, &l.linear2})
      order.push_back(layer);
  order.push_back(&packed->decoder);
  auto aligned = [](size_t floats) { return (floats + 15) / 16 * 16; };  // 64-byte boundaries
  size_t total = 0;
  for (const LinearLayer* layer : order)
    total += aligned(kernels.packed_floats(layer->in, layer->out));
  if (total > 0) {
    float* block = detail::aligned_alloc_floats(total);
    packed->owned.push_back(block);
    for (LinearLayer* layer : order) {
      kernels.pack(layer->weight, layer->in, layer->out, block);
      layer->packed = block;
      block += aligned(kernels.packed_floats(layer->in, layer->out));
    }
  }
  policy.packed_ = std::move(packed);
}

LoadResult Policy::load_buffer(const void* data, size_t size, const LoadOptions& options) {
  return PolicyLoader::load(data, size, options);
}

LoadResult Policy::load_file(const std::string& path, const LoadOptions& options) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return fail(LoadError::kFileUnreadable, "cannot open '" + path + "'");
  std::streamoff size = in.tellg();
  if (size < 0) return fail(LoadError::kFileUnreadable, "cannot read '" + path + "'");
  if (size > (std::streamoff{1} << 31))
    return fail(LoadError::kCorrupt, "'" + path + "' is larger than 2 GiB");
  std::vector<char> bytes(static_cast<size_t>(size));
  in.seekg(0);
  if (!in.read(bytes.data(), size))
    return fail(LoadError::kFileUnreadable, "cannot read '" + path + "'");
  LoadResult r = load_buffer(bytes.data(), bytes.size(), options);
  if (!r.ok()) r.message = path + ": " + r.message;
  return r;
}

}  // namespace amorph
