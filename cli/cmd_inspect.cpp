// amorph inspect FILE [--json]: everything a policy file holds.
#include <cmath>
#include <cstdio>

#include "amorph/policy.h"
#include "args.h"
#include "commands.h"
#include "json.h"

namespace amorph::cli {
namespace {

const char* norm_name(NormPlacement p) { return p == NormPlacement::kPreNorm ? "pre" : "post"; }
const char* squash_name(OutputSquash s) { return s == OutputSquash::kTanh ? "tanh" : "identity"; }

std::string shape_text(const std::vector<uint32_t>& shape) {
  std::string s;
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? "x" : "") + std::to_string(shape[i]);
  return s;
}

struct Stats {
  double min = 0, max = 0, mean = 0, rms = 0;
};
Stats stats_of(std::span<const float> d) {
  Stats s;
  if (d.empty()) return s;
  s.min = s.max = d[0];
  for (float v : d) {
    s.min = std::min<double>(s.min, v);
    s.max = std::max<double>(s.max, v);
    s.mean += v;
    s.rms += double(v) * v;
  }
  s.mean /= d.size();
  s.rms = std::sqrt(s.rms / d.size());
  return s;
}

}  // namespace

int run_inspect(int argc, char** argv) {
  ArgParser args("amorph inspect", "Print a policy file's format version, network configuration, "
                                   "metadata and tensors (after full verification).");
  args.positional("FILE", "the policy file (.amorph)");
  args.flag("--json", "one JSON object on stdout instead of text");
  if (!args.parse(argc, argv)) return args.exit_code();
  const std::string path = args.positional_value(0);
  LoadResult r = Policy::load_file(path);
  if (!r.ok()) {
    std::fprintf(stderr, "amorph inspect: %s [%s]\n", r.message.c_str(), to_string(r.error));
    return 1;
  }
  const Policy& p = *r.policy;
  const NetworkConfig& c = p.config();
  const PolicyMetadata& m = p.metadata();
  char crc[16], file_crc[16];
  std::snprintf(crc, sizeof crc, "%08x", p.weights_crc32());
  std::snprintf(file_crc, sizeof file_crc, "%08x", p.file_crc32());

  if (args.set("--json")) {
    Json j;
    j.begin_object();
    j.field("file", path).field("file_bytes", static_cast<unsigned long long>(p.file_size()));
    j.field("format_version", std::to_string(p.format_major()) + "." + std::to_string(p.format_minor()));
    j.key("config").begin_object();
    j.field("features_per_token", c.features_per_token).field("token_layout", c.token_layout);
    j.field("d_model", c.d_model).field("heads", c.heads).field("ff_dim", c.ff_dim);
    j.field("layers", c.layers).field("outputs_per_token", c.outputs_per_token);
    j.field("encoder_scale", c.encoder_scale).field("norm_placement", norm_name(c.norm_placement));
    j.field("final_norm", c.final_norm).field("condition_decoder", c.condition_decoder);
    j.field("output_squash", squash_name(c.output_squash)).field("output_scale", c.output_scale);
    j.field("layer_norm_eps", c.layer_norm_eps);
    j.end_object();
    j.field("parameters", static_cast<long long>(c.parameter_count()));
    j.field("weights_crc32", crc);
    j.field("file_crc32", file_crc);
    j.key("metadata").begin_object();
    j.field("role", m.role);
    j.key("trained_on").begin_array();
    for (const auto& s : m.trained_on) j.value(s);
    j.end_array();
    j.field("training_steps", static_cast<unsigned long long>(m.training_steps));
    j.field("created_utc", m.created_utc).field("program_version", m.program_version);
    j.field("notes", m.notes);
    j.end_object();
    j.key("tensors").begin_array();
    for (const TensorView& t : p.tensors()) {
      Stats s = stats_of(t.data);
      j.begin_object().field("name", t.name).key("shape").array(t.shape);
      j.field("min", s.min).field("max", s.max).field("mean", s.mean).field("rms", s.rms);
      j.end_object();
    }
    j.end_array();
    j.field("kernels", p.kernel_name());
    j.end_object();
    std::printf("%s\n", j.str().c_str());
    return 0;
  }

  std::printf("%s\n", path.c_str());
  std::printf("  format            %u.%u, %zu bytes, file crc32 %s, weights crc32 %s (verified)\n",
              p.format_major(), p.format_minor(), p.file_size(), file_crc, crc);
  std::printf("network\n");
  std::printf("  tokens            %d features, layout '%s'\n", c.features_per_token,
              c.token_layout.c_str());
  std::printf("  d_model %d, heads %d, ff %d, layers %d, outputs per token %d\n", c.d_model,
              c.heads, c.ff_dim, c.layers, c.outputs_per_token);
  std::printf("  encoder scale     %g\n", c.encoder_scale);
  std::printf("  norm              %s-norm, final norm %s, layer_norm_eps %g\n",
              norm_name(c.norm_placement), c.final_norm ? "yes" : "no", c.layer_norm_eps);
  std::printf("  decoder           %s (%d inputs)\n",
              c.condition_decoder ? "conditioned on the token" : "plain", c.decoder_inputs());
  std::printf("  output            %g * %s\n", c.output_scale, squash_name(c.output_squash));
  std::printf("  parameters        %lld\n", static_cast<long long>(c.parameter_count()));
  std::printf("  flops per call    %.2f MFLOP at 7 limbs\n", c.flops(7) / 1e6);
  std::printf("metadata\n");
  std::printf("  role              %s\n", m.role.empty() ? "-" : m.role.c_str());
  std::string trained;
  for (size_t i = 0; i < m.trained_on.size(); ++i) trained += (i ? ", " : "") + m.trained_on[i];
  std::printf("  trained on        %s\n", trained.empty() ? "-" : trained.c_str());
  std::printf("  training steps    %llu\n", static_cast<unsigned long long>(m.training_steps));
  std::printf("  created (UTC)     %s\n", m.created_utc.empty() ? "-" : m.created_utc.c_str());
  std::printf("  program version   %s\n", m.program_version.empty() ? "-" : m.program_version.c_str());
  if (!m.notes.empty()) std::printf("  notes             %s\n", m.notes.c_str());
  std::printf("tensors (%zu)\n", p.tensors().size());
  for (const TensorView& t : p.tensors()) {
    Stats s = stats_of(t.data);
    std::printf("  %-28s %-10s min %+.4f max %+.4f mean %+.4f rms %.4f\n", t.name.c_str(),
                shape_text(t.shape).c_str(), s.min, s.max, s.mean, s.rms);
  }
  std::printf("kernels             %s\n", p.kernel_name());
  return 0;
}

}  // namespace amorph::cli
