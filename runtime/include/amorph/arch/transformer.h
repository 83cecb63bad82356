// The AMORPHEUS transformer's settings: attention over all limbs, no graph (schemas/policy.fbs,
// TransformerConfig, gives the computation and the tensors). Plain data; no allocation.
#pragma once

namespace amorph {

enum class NormPlacement { kPostNorm, kPreNorm };

struct TransformerConfig {
  static constexpr const char* kName = "transformer";
  int d_model = 0;                  // D
  int heads = 0;                    // D % heads == 0
  int ff_dim = 0;                   // FF
  int layers = 0;
  float encoder_scale = 1.0f;       // sqrt(D) in the paper
  NormPlacement norm_placement = NormPlacement::kPostNorm;
  bool final_norm = false;
  bool condition_decoder = false;   // decoder input is concat(h, token): D + F wide
  float layer_norm_eps = 1e-5f;

  // The decoder's input width for tokens of F features: D, or D + F when conditioned.
  int decoder_inputs(int features_per_token) const {
    return d_model + (condition_decoder ? features_per_token : 0);
  }
};

}  // namespace amorph
