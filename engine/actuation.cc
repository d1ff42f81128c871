#include "engine/actuation.h"

#include <algorithm>
#include <cmath>

namespace springbok::engine {

double AvailableTorque(double torque_limit, double velocity_limit, double qd, double sign) {
  const double driving_speed = std::max(0.0, sign * qd);
  return torque_limit * std::clamp(1.0 - driving_speed / velocity_limit, 0.0, 1.0);
}

AffineJointTorque PdMotorTorque(const Model& model, const Data& data) {
  const double dt = model.options.dt;
  const auto qj = data.q.tail<kNumJoints>();
  const auto qd = data.v.tail<kNumJoints>();
  const VecJ& kp = model.actuator.kp;
  const VecJ& kd = model.actuator.kd;
  const VecJ tau_e = kp.cwiseProduct(data.q_target - qj) + kd.cwiseProduct(data.qd_target - qd) +
                     data.tau_feedforward;
  AffineJointTorque out;
  for (int j = 0; j < kNumJoints; ++j) {
    const double limit = AvailableTorque(model.torque_limit[j], model.velocity_limit[j], qd[j],
                                         tau_e[j] >= 0.0 ? 1.0 : -1.0);
    out.limit[j] = limit;
    if (std::abs(tau_e[j]) > limit) {
      out.tau0[j] = std::copysign(limit, tau_e[j]);
      out.slope[j] = 0.0;
    } else {
      out.tau0[j] = tau_e[j] - dt * kp[j] * qd[j];
      out.slope[j] = dt * kd[j] + dt * dt * kp[j];
    }
  }
  return out;
}

AffineJointTorque PassiveTorque(const Model& model, const Data& data, KneeSpringTorque* springs) {
  const double dt = model.options.dt;
  AffineJointTorque out;
  out.tau0 = -model.damping.cwiseProduct(data.v.tail<kNumJoints>());
  out.slope = dt * model.damping;
  *springs = KneeSpringTorque{};
  for (int l = 0; l < kNumLegs; ++l) {
    const JointSpringTable& table = data.knee_spring[l];
    if (!table.active()) continue;
    const int j = LegJoint(l, 2);  // KFE
    const double sign = model.knee_flexion_sign[l];
    double tau_s, k_q;  // in flexion coordinates; k_q is the same in joint coordinates
    table.TorqueAndRate(sign * data.q[7 + j], &tau_s, &k_q);
    if (k_q < 0.0) {
      springs->tau0[l] = sign * tau_s + dt * k_q * data.v[6 + j];
      springs->slope[l] = -dt * dt * k_q;
    } else {
      springs->tau0[l] = sign * tau_s;
    }
    out.tau0[j] += springs->tau0[l];
    out.slope[j] += springs->slope[l];
  }
  return out;
}

}  // namespace springbok::engine
