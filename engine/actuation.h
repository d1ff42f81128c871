// Joint torques of one step, linearised in the step's joint accelerations so that stiff PD gains
// and damping can be integrated implicitly (DESIGN.md section 2).
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// A joint torque that is affine in the joint acceleration a over the step:
/// tau_j = tau0_j - slope_j * a_j, with slope_j >= 0 (0 for an explicit torque).
struct AffineJointTorque {
  VecJ tau0 = VecJ::Zero();   // N m
  VecJ slope = VecJ::Zero();  // N m s^2 / rad
  VecJ At(const VecJ& a) const { return tau0 - slope.cwiseProduct(a); }
};

/// PD motor torque evaluated at the end-of-step state, v+ = v + dt a and q+ = q + dt v+:
///   tau = kp (q* - q - dt v+) + kd (qd* - v+) + tau_ff
///       = [tau_e - dt kp qd] - (dt kd + dt^2 kp) a,   tau_e = kp (q* - q) + kd (qd* - qd) + tau_ff.
/// A joint whose explicit torque tau_e exceeds its torque limit is saturated: it gets the
/// explicit torque clamped to the limit and no slope.
AffineJointTorque PdMotorTorque(const Model& model, const Data& data);

/// Passive joint torque (viscous damping, implicit): tau = -d v+ = -d qd - dt d a.
AffineJointTorque PassiveTorque(const Model& model, const Data& data);

}  // namespace springbok::engine
