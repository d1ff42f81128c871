#include "engine/data.h"

namespace springbok::engine {

Data::Data(const Model& model)
    : q(NeutralConfiguration()),
      v(VecV::Zero()),
      q_target(model.q_stand),
      qd_target(VecJ::Zero()),
      tau_feedforward(VecJ::Zero()),
      M(MatV::Zero()),
      bias(VecV::Zero()),
      tau(VecV::Zero()),
      vdot(VecV::Zero()),
      tau_motor(VecJ::Zero()),
      tau_passive(VecJ::Zero()) {
  q.tail<kNumJoints>() = model.q_stand;
  for (int l = 0; l < kNumLegs; ++l) {
    p_WF[l].setZero();
    J_foot_base[l].setZero();
    J_foot_leg[l].setZero();
    factor.D_inv[l].setIdentity();
    factor.B_D_inv[l].setZero();
  }
  for (int b = 0; b < kNumBodies; ++b) {
    I_articulated[b].setZero();
    U[b].setZero();
    D_inv[b] = 0.0;
    u[b] = 0.0;
  }
}

}  // namespace springbok::engine
