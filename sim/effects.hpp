// The terms of the model a contact loop is compiled with. Chosen once per run from the
// scene's resolved `effects` (io/scene_json.cpp) and the parameters of each kind of contact:
// the pair loop and each wall's loop get their own set (a frictionless wall in a frictional
// packing has no tangential term, and no history).
#pragma once

namespace hopper {

struct Effects {
  int normal = 0;  // the normal model: its index in contact_law.hpp's NormalModels
  bool friction = false;
  bool normal_damping = false;
  bool tangential_damping = false;
  bool rolling = false;
};
// The compile-time form of each set and the one switch over them: contact_law.hpp (FxOf,
// dispatch_effects).

}  // namespace hopper
