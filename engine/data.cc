#include "engine/data.h"

namespace springbok::engine {

static_assert(alignof(Data) == 64, "see the comment on Data");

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
      tau_passive(VecJ::Zero()),
      tau_spring(VecJ::Zero()),
      joint_limit_torque(VecJ::Zero()) {
  reach = ComputeReachBounds(model);
  foot_friction.fill(model.options.friction);
  body_friction = model.options.friction;
  foot_contact.fill(false);
  for (Vec3& f : contact_force_W) f.setZero();
  for (Vec3& f : body_contact_force_W) f.setZero();
  for (Vec3& f : foot_force_W) f.setZero();
  for (Vec3& y : solver.y) y.setZero();
  q.tail<kNumJoints>() = model.q_stand;
  for (int l = 0; l < kNumLegs; ++l) {
    p_WF[l].setZero();
    J_foot_base[l].setZero();
    J_foot_leg[l].setZero();
    factor.D_inv[l].setIdentity();
    factor.B_D_inv[l].setZero();
  }
  factor.schur_L.setIdentity();
  factor.schur_inv_diag.setOnes();
}

}  // namespace springbok::engine
