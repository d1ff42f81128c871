#include "engine/step.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "engine/actuation.h"
#include "engine/arrow_factor.h"
#include "engine/crba.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"

namespace springbok::engine {

void Integrate(const Model& model, Data* data) {
  const double dt = model.options.dt;
  VecQ& q = data->q;
  const VecV& v = data->v;
  const Eigen::Quaterniond quat(q[3], q[4], q[5], q[6]);
  q.head<3>() += dt * (quat * Vec3(v.segment<3>(0)));
  // Exponential map of the body angular velocity: quat <- quat * (cos(|w|dt/2), sin(|w|dt/2) w/|w|).
  const Vec3 w = v.segment<3>(3);
  const double angle = w.norm() * dt;
  Eigen::Quaterniond dq = Eigen::Quaterniond::Identity();
  if (angle > 1e-12) dq = Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / w.norm()));
  Eigen::Quaterniond next = quat * dq;
  next.normalize();
  q[3] = next.w();
  q[4] = next.x();
  q[5] = next.y();
  q[6] = next.z();
  q.tail<kNumJoints>() += dt * v.tail<kNumJoints>();
  data->time += dt;
}

void Step(const Model& model, Data* data) {
  ForwardKinematics(model, data);
  BiasForces(model, data);
  MassMatrix(model, data);

  AffineJointTorque motor = PdMotorTorque(model, *data);
  const AffineJointTorque passive = PassiveTorque(model, *data);

  // Solve (M + diag(slopes)) a = tau0 - bias. A joint whose implicit torque ends up beyond its
  // limit is clamped there (explicit, no slope) and the system solved again; each pass clamps at
  // least one more joint, so this ends within kNumJoints passes (in practice 0 or 1).
  VecV rhs;
  VecJ a_joint;
  for (int pass = 0; pass <= kNumJoints; ++pass) {
    if (!FactorMassMatrix(data->M, motor.slope + passive.slope, &data->factor)) {
      throw std::runtime_error("engine::Step: mass matrix is not positive definite");
    }
    rhs.head<6>() = -data->bias.head<6>();
    rhs.tail<kNumJoints>() = motor.tau0 + passive.tau0 - data->bias.tail<kNumJoints>();
    data->vdot = SolveMassMatrix(data->factor, rhs);
    a_joint = data->vdot.tail<kNumJoints>();
    const VecJ tau = motor.At(a_joint);
    bool clamped = false;
    for (int j = 0; j < kNumJoints; ++j) {
      if (std::abs(tau[j]) > model.torque_limit[j]) {
        motor.tau0[j] = std::copysign(model.torque_limit[j], tau[j]);
        motor.slope[j] = 0.0;
        clamped = true;
      }
    }
    if (!clamped) break;
  }
  data->tau_motor = motor.At(a_joint);
  data->tau_passive = passive.At(a_joint);
  data->tau.head<6>().setZero();
  data->tau.tail<kNumJoints>() = data->tau_motor + data->tau_passive;

  data->v += model.options.dt * data->vdot;
  Integrate(model, data);
}

}  // namespace springbok::engine
