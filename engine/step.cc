#include "engine/step.h"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "engine/actuation.h"
#include "engine/arrow_factor.h"
#include "engine/body_collision.h"
#include "engine/contact_solver.h"
#include "engine/crba.h"
#include "engine/foot_collision.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"

namespace springbok::engine {
namespace {

// Semi-implicit Euler position update with the velocity v_pos (the new velocity, plus the
// position-correction pseudo-velocity when contacts penetrate).
void IntegratePositions(const Model& model, const VecV& v_pos, Data* data) {
  const double dt = model.options.dt;
  VecQ& q = data->q;
  const Eigen::Quaterniond quat(q[3], q[4], q[5], q[6]);
  q.head<3>() += dt * (quat * Vec3(v_pos.segment<3>(0)));
  // Exponential map of the body angular velocity: quat <- quat * exp(w dt / 2).
  const Vec3 w = v_pos.segment<3>(3);
  const double angle = w.norm() * dt;
  Eigen::Quaterniond dq = Eigen::Quaterniond::Identity();
  if (angle > 1e-12) dq = Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / w.norm()));
  Eigen::Quaterniond next = quat * dq;
  next.normalize();
  q[3] = next.w();
  q[4] = next.x();
  q[5] = next.y();
  q[6] = next.z();
  q.tail<kNumJoints>() += dt * v_pos.tail<kNumJoints>();
  data->time += dt;
}

// Whether the velocity v_next, solved with the contacts detected at the start of the step, moves
// a foot or a body shape farther in the step than the margin it was detected with (computed from
// its speed at the start). An impulse within the step can do that: the base box striking a stair
// edge flings a light leg (in the stress test one foot went from 4 to 40 rad/s of joint speed in
// a step, travelled 8 cm and sank 2.3 cm into a riser that no contact had been detected on).
// Sets data->v_body_next to the bodies' velocities under v_next when it gets that far.
bool OutrunsDetection(const Model& model, const VecV& v_next, Data* data) {
  const double dt = model.options.dt;
  // A bound first, which settles most steps: the velocity of a point of leg l changes by at most
  // |dv_lin| + R |dw| + sum_k R_k |dqd_k| over the leg's joints (data->reach: every point is within
  // R of the base origin and within R_k of joint k's). If that moves it less than contact_margin
  // in the step, it travels at most dt times its old speed plus contact_margin: within its margin.
  const VecV dv = v_next - data->v;
  double dqd = 0.0;
  for (int j = 0; j < kNumJoints; j += kJointsPerLeg) {
    double leg = 0.0;
    for (int k = 0; k < kJointsPerLeg; ++k)
      leg += data->reach.joint[j + k] * std::abs(dv[6 + j + k]);
    dqd = std::max(dqd, leg);
  }
  const double dspeed = dv.head<3>().norm() + data->reach.base * dv.segment<3>(3).norm() + dqd;
  if (dt * dspeed <= model.options.contact_margin) return false;

  std::array<Motion, kNumBodies>& v_body_next = data->v_body_next;
  BodyVelocities(model, *data, v_next, &v_body_next);
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const int shank = LegBody(leg, 2);
    const double travel = dt * FootSpeed(model, leg, v_body_next[shank]);
    if (travel > FootMargin(model, FootSpeed(model, leg, data->v_body[shank]))) return true;
  }
  for (const CollisionShape& shape : model.collision_shapes) {
    const double margin = ShapeMargin(model, ShapeSpeed(shape, data->v_body[shape.body]));
    const double speed_next = ShapeSpeed(shape, v_body_next[shape.body]);
    // A margin at its cap does not grow with the speed: detecting again would find the same.
    if (dt * speed_next > margin && ShapeMargin(model, speed_next) > margin) return true;
  }
  return false;
}

void StepImpl(const Model& model, const terrains::Heightfield* terrain, Data* data) {
  const double dt = model.options.dt;
  ForwardKinematics(model, data);
  BiasForces(model, data);
  MassMatrix(model, data);

  // Collision detection, with the margins of the shapes' speeds in data->v_body.
  const auto detect = [&] {
    data->contacts.Clear();
    if (terrain == nullptr) return;
    CollideFeet(model, *terrain, *data, &data->contacts);
    if (!model.collision_shapes.empty()) {
      CollideBodies(model, *terrain, *data, &data->contacts);
    }
  };
  detect();

  const AffineJointTorque pd = PdMotorTorque(model, *data);
  KneeSpringTorque springs;
  const AffineJointTorque passive = PassiveTorque(model, *data, &springs);

  // External wrench on the base, from W into the base's generalised force (in B).
  const Mat3& R_WB = data->X_WB[0].R;
  Vec6 base_force;
  base_force << R_WB.transpose() * data->external_force_W,
      R_WB.transpose() * data->external_torque_W;

  // Solve (M + diag(slopes)) a = tau0 - bias + J^T lambda / dt with the constraints. A joint whose
  // implicit torque ends up beyond its limit is clamped there (explicit, no slope) and the step
  // solved again; each pass clamps at least one more joint, so this ends within kNumJoints passes
  // (in practice 0 or 1).
  AffineJointTorque motor;
  VecV v_next;
  data->solver.fell_back = false;
  VecJ a_joint;
  const auto solve = [&] {
    motor = pd;
    VecV rhs;
    for (int pass = 0; pass <= kNumJoints; ++pass) {
      if (!FactorMassMatrix(data->M, motor.slope + passive.slope, &data->factor)) {
        throw std::runtime_error("engine::Step: mass matrix is not positive definite");
      }
      rhs.head<6>() = base_force - data->bias.head<6>();
      rhs.tail<kNumJoints>() = motor.tau0 + passive.tau0 - data->bias.tail<kNumJoints>();
      const VecV v_free = data->v + dt * SolveMassMatrix(data->factor, rhs);
      BuildConstraints(model, v_free, data);
      v_next = v_free;
      if (data->solver.num_blocks > 0) {
        VecV dv = SolveConstraints(model, data);
        // The extrapolation can land the sweeps where they cycle although the plain sweeps from
        // the same warm start converge: a solve that extrapolated and stopped early unconverged
        // (it stalled) is done again from the start without, the same bits as with
        // contact_extrapolation off. Most of these are steps that the plain sweeps do not
        // converge on either (the rough probe: 7-11 steps in 80k, stairs 20-45). One that spent
        // all of contact_iterations is not: it was still making progress, and those steps would
        // pay the iterations twice.
        if (data->solver.residual > model.options.contact_tolerance &&
            data->solver.extrapolations > 0 &&
            data->solver.iterations < model.options.contact_iterations) {
          const int first = data->solver.iterations;
          BuildConstraints(model, v_free, data);
          dv = SolveConstraints(model, data, /*allow_extrapolation=*/false);
          data->solver.iterations += first;
          data->solver.fell_back = true;
        }
        v_next += dv;
      }
      a_joint = (v_next.tail<kNumJoints>() - data->v.tail<kNumJoints>()) / dt;
      const VecJ tau = motor.At(a_joint);
      bool clamped = false;
      for (int j = 0; j < kNumJoints; ++j) {
        if (std::abs(tau[j]) <= motor.limit[j]) continue;
        // The envelope for the direction the torque actually takes.
        motor.limit[j] = AvailableTorque(model.torque_limit[j], model.velocity_limit[j],
                                         data->v[6 + j], tau[j] >= 0.0 ? 1.0 : -1.0);
        if (std::abs(tau[j]) <= motor.limit[j]) continue;
        motor.tau0[j] = std::copysign(motor.limit[j], tau[j]);
        motor.slope[j] = 0.0;
        clamped = true;
      }
      if (!clamped) break;
    }
  };
  solve();
  // A shape that the step's impulses sped up beyond its detection margin: detect again with the
  // margins of the new velocity and solve again (once; rare: a hard impact elsewhere on the robot).
  data->redetected = false;
  if (terrain != nullptr && OutrunsDetection(model, v_next, data)) {
    std::swap(data->v_body, data->v_body_next);
    detect();
    std::swap(data->v_body, data->v_body_next);
    solve();
    data->redetected = true;
  }
  data->tau_motor = motor.At(a_joint);
  data->tau_passive = passive.At(a_joint);
  data->tau_spring = springs.At(a_joint);
  data->tau.head<6>() = base_force;
  data->tau.tail<kNumJoints>() = data->tau_motor + data->tau_passive;
  data->vdot = (v_next - data->v) / dt;
  data->v = v_next;

  // Penetration beyond the slop is removed through the positions only (split impulse).
  VecV v_pos = data->v;
  if (data->contacts.count > 0) {
    v_pos += PositionCorrection(model, *data);
  }
  StoreContactResults(model, data);
  IntegratePositions(model, v_pos, data);
}

}  // namespace

void Integrate(const Model& model, Data* data) { IntegratePositions(model, data->v, data); }

void Step(const Model& model, Data* data) { StepImpl(model, nullptr, data); }

void Step(const Model& model, const terrains::Heightfield& terrain, Data* data) {
  StepImpl(model, &terrain, data);
}

}  // namespace springbok::engine
