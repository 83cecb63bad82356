// Where each feature of a limb token starts: the one definition of the offsets of the token
// layout that amorph/sim/env.h describes (Env::observe writes through it, analyses that read a
// feature back, such as `amorph attention`'s joint angle, read through it).
//
// A layout is fixed by its number of limb-type slots S (4 for the SMP bodies, 6 for NerveNet's):
//   [0, 3) xpos  [3, 6) xvelp  [6, 9) xvelr  [9, 12) expmap  [12, 12 + S) limb type
//   [12 + S] angle (q - lo) / (hi - lo)  [13 + S, 15 + S) range
// and named by Env::token_layout() and the policies trained on it ("smp-limb-19",
// "nervenet-limb-21", "limb-F" for another S).
//
// Plain constexpr values; nothing allocates except the name.
#pragma once

#include <charconv>
#include <optional>
#include <string>
#include <string_view>

namespace amorph::sim {

struct TokenFields {
  static constexpr int kXpos = 0, kXvelp = 3, kXvelr = 6, kExpmap = 9, kLimbType = 12;
  static constexpr int kAngleWidth = 1, kRangeWidth = 2;
  static constexpr int kSmpTypeSlots = 4, kNerveNetTypeSlots = 6;

  int type_slots = kSmpTypeSlots;  // S, the limb-type one-hot's width

  constexpr int angle() const { return kLimbType + type_slots; }    // the normalised joint angle
  constexpr int range() const { return angle() + kAngleWidth; }     // (180 + lo) / 360, then hi
  constexpr int features() const { return range() + kRangeWidth; }  // F = 15 + S
};
static_assert(TokenFields{}.features() == 19 && TokenFields{}.angle() == 16);

// The layout's name for S type slots, as Env::token_layout() gives it.
inline std::string token_layout_name(int type_slots) {
  if (type_slots == TokenFields::kSmpTypeSlots) return "smp-limb-19";
  if (type_slots == TokenFields::kNerveNetTypeSlots) return "nervenet-limb-21";
  return "limb-" + std::to_string(TokenFields{type_slots}.features());
}

// The fields of a layout named by token_layout_name(); nullopt for any other name (a policy
// converted with a layout of its own, a critic's "...+action").
inline std::optional<TokenFields> token_fields(std::string_view layout) {
  for (int slots : {TokenFields::kSmpTypeSlots, TokenFields::kNerveNetTypeSlots})
    if (layout == token_layout_name(slots)) return TokenFields{slots};
  constexpr std::string_view kGeneric = "limb-";
  if (layout.substr(0, kGeneric.size()) != kGeneric) return std::nullopt;
  const std::string_view digits = layout.substr(kGeneric.size());
  int features = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), features);
  const TokenFields fields{features - TokenFields{0}.features()};
  if (ec != std::errc() || end != digits.data() + digits.size() || fields.type_slots < 1 ||
      layout != token_layout_name(fields.type_slots))
    return std::nullopt;
  return fields;
}

}  // namespace amorph::sim
