// Joint torques of one step, linearised in the step's joint accelerations so that stiff PD gains
// and damping can be integrated implicitly (DESIGN.md section 2).
#pragma once

#include <array>
#include <limits>

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// A joint torque that is affine in the joint acceleration a over the step:
/// tau_j = tau0_j - slope_j * a_j, with slope_j >= 0 (0 for an explicit torque).
struct AffineJointTorque {
  VecJ tau0 = VecJ::Zero();                                              // N m
  VecJ slope = VecJ::Zero();                                             // N m s^2 / rad
  VecJ limit = VecJ::Constant(std::numeric_limits<double>::infinity());  // |tau| bound (N m)
  VecJ At(const VecJ& a) const { return tau0 - slope.cwiseProduct(a); }
};

/// PD motor torque evaluated at the end-of-step state, v+ = v + dt a and q+ = q + dt v+:
///   tau = kp (q* - q - dt v+) + kd (qd* - v+) + tau_ff
///       = [tau_e - dt kp qd] - (dt kd + dt^2 kp) a,   tau_e = kp (q* - q) + kd (qd* - qd) +
///       tau_ff.
/// The torque available follows the motor's torque-speed envelope: the full torque_limit when
/// braking (torque against the joint velocity), falling linearly to zero at velocity_limit when
/// driving (torque along it):
///   limit_j = torque_limit_j * clamp(1 - max(0, sign(tau_j) qd_j) / velocity_limit_j, 0, 1),
/// evaluated with the start-of-step velocity and the sign of tau_e. A joint whose explicit torque
/// tau_e exceeds its limit is saturated: it gets the explicit torque clamped to the limit and no
/// slope.
AffineJointTorque PdMotorTorque(const Model& model, const Data& data);

/// The envelope above for one joint: the largest |tau| available at joint velocity qd when
/// pushing in the direction of `sign` (+1 or -1).
double AvailableTorque(double torque_limit, double velocity_limit, double qd, double sign);

/// The knee springs' torque of one step on each leg's KFE: tau_l = tau0[l] - slope[l] * a_KFE.
struct KneeSpringTorque {
  std::array<double, kNumLegs> tau0{};   // N m
  std::array<double, kNumLegs> slope{};  // N m s^2 / rad
  /// The springs' joint torques (zero on HAA and HFE) for joint accelerations a.
  VecJ At(const VecJ& a) const {
    VecJ tau = VecJ::Zero();
    for (int l = 0; l < kNumLegs; ++l) {
      tau[LegJoint(l, 2)] = tau0[l] - slope[l] * a[LegJoint(l, 2)];
    }
    return tau;
  }
};

/// Passive joint torque: viscous damping, implicit, tau = -d v+ = -d qd - dt d a, plus the knee
/// springs of data.knee_spring, linearised about the start of the step:
///   tau_s(q+) ~ tau_s(q) + k_q dt (qd + dt a),  k_q = d(tau_s)/dq,
/// implicit where the spring stiffens (k_q < 0, the spring's own stiffness adds to the
/// diagonal), explicit where k_q >= 0 (slack, or a cam whose lever arm shrinks) so that the
/// factorised matrix stays positive definite. The springs' part alone is returned in *springs.
AffineJointTorque PassiveTorque(const Model& model, const Data& data, KneeSpringTorque* springs);

}  // namespace springbok::engine
