// The parametric families, one definition each: the builder of a variant's model, the task
// rules, the limb-type vocabulary of its tokens, the one-hot width (hence the token layout) and
// the reset noise (docs/reference.md §3, §4, §6). Internal to the morphology part.
//
// Adding a family: a value in `Family` (morphology.h), one function in families.cpp that returns
// its FamilyDefinition, and its case in family_definition()'s switch, which has no default, so a
// family without a definition does not compile (-Werror=switch).
#pragma once

#include <string>
#include <vector>

#include "amorph/sim/morphology.h"
#include "model_spec.h"

namespace amorph::sim::detail {

// The model of a variant. `limbs` are the bodies kept besides the torso, any order; empty means
// the full model. The hopper family instead reads `limbs` as its leg chain from the hip down.
using ModelBuilder = bool (*)(const std::vector<std::string>& limbs, ModelSpec* out,
                              std::string* error);

struct FamilyDefinition {
  const char* name =
      nullptr;  // "walker", ..., "custom": what to_string() and family_from_string() use
  ModelBuilder build = nullptr;    // nullptr for kCustom (a user's file has no generated model)
  std::vector<std::string> limbs;  // the full model's limbs in pre-order, torso excluded
  TaskRules rules;                 // before the named variants' own threshold changes
  std::vector<LimbTypeRule> limb_types;           // the reference's rules, quirks included
  std::vector<LimbTypeRule> intended_limb_types;  // what they meant where that differs, else {}
  int type_slots = 4;                             // one-hot width: 4 (SMP) or 6 (NerveNet)
  ResetNoise reset_noise = ResetNoise::kUniform;
};

// The definition of `family`, built once; the reference lives for the program.
const FamilyDefinition& family_definition(Family family);

}  // namespace amorph::sim::detail
