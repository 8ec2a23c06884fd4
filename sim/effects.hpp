// The terms of the model a contact loop is compiled with. Chosen once per run from the
// scene's resolved `effects` (io/scene_json.cpp) and the parameters of each kind of contact:
// the pair loop and each wall's loop get their own set (a frictionless wall in a frictional
// packing has no tangential term, and no history).
#pragma once

namespace hopper {

struct Effects {
  bool friction = false;
  bool normal_damping = false;
  bool tangential_damping = false;
  bool rolling = false;

  constexpr int index() const {
    return (friction ? 1 : 0) | (normal_damping ? 2 : 0) | (tangential_damping ? 4 : 0) |
           (rolling ? 8 : 0);
  }
};

}  // namespace hopper
