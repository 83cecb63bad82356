// The parametric families: each builds the ModelSpec of one variant from a line of configuration
// (the limbs it keeps), and knows its task rules and limb-type vocabulary (facts.md 3, 4, 6).
// Internal to the morphology part.
#pragma once

#include <string>
#include <vector>

#include "amorph/sim/morphology.h"
#include "model_spec.h"

namespace amorph::sim::detail {

// The model of a variant. `limbs` are the bodies kept besides the torso, any order; empty means
// the full model. The hopper family instead reads `limbs` as its leg chain from the hip down:
// "thigh", then any number of shank segments (named, e.g. "leg", "lower_leg"), then "foot".
bool build_model(Family family, const std::vector<std::string>& limbs, ModelSpec* out,
                 std::string* error);

// The limbs of the family's full model in pre-order, torso excluded (for the hopper: hopper_4's).
std::vector<std::string> full_model_limbs(Family family);

// The family's task rules before per-variant threshold changes, its limb-type rules (the
// reference's, quirks included), the rules it meant where they differ (else empty), one-hot
// width and reset noise. kCustom gives the generic walker-like rules.
TaskRules family_rules(Family family);
std::vector<LimbTypeRule> family_limb_types(Family family);
std::vector<LimbTypeRule> family_intended_limb_types(Family family);
int family_type_slots(Family family);
ResetNoise family_reset_noise(Family family);

}  // namespace amorph::sim::detail
