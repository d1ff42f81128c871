// Whole-robot mechanical quantities summed body by body, for tests that check the engine against
// them (independent of the mass matrix).
#pragma once

#include "engine/data.h"
#include "engine/kinematics.h"
#include "engine/model.h"

namespace springbok::testing {

/// Kinetic energy sum_b 1/2 v_b^T I_b v_b (J) of the state in data (runs ForwardKinematics).
inline double KineticEnergy(const engine::Model& model, engine::Data* data) {
  engine::ForwardKinematics(model, data);
  double e = 0.0;
  for (int b = 0; b < engine::kNumBodies; ++b) {
    e += model.inertia[b].KineticEnergy(data->v_body[b]);
  }
  return e;
}

}  // namespace springbok::testing
