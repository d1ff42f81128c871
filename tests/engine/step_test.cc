// The physics step: conservation laws in free flight, free fall, implicit PD against explicit PD,
// torque saturation and the absence of heap allocation.
#include "engine/step.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "engine/aba.h"
#include "engine/actuation.h"
#include "engine/crba.h"
#include "engine/kinematics.h"
#include "robots/anymal_c.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/mechanics.h"
#include "tests/support/random_state.h"

namespace springbok::engine {
namespace {

// World-frame spatial momentum about the world origin, summed body by body.
Force WorldMomentum(const Model& model, Data* data) {
  ForwardKinematics(model, data);
  Force h;
  for (int b = 0; b < kNumBodies; ++b) {
    h += data->X_WB[b].Act(model.inertia[b] * data->v_body[b]);
  }
  return h;
}

Vec3 CentreOfMass(const Model& model, Data* data) {
  ForwardKinematics(model, data);
  Vec3 c = Vec3::Zero();
  for (int b = 0; b < kNumBodies; ++b) {
    c += model.inertia[b].mass * data->X_WB[b].ActPoint(model.inertia[b].Com());
  }
  return c / model.TotalMass();
}

// A free-floating robot: no gravity, no actuation, no damping, and joint limits out of reach
// (a limit is an inelastic one-sided constraint, not part of what is conserved).
Model FreeFloating(double dt) {
  Model model = robots::AnymalC();
  model.q_lower.setConstant(-1e3);
  model.q_upper.setConstant(1e3);
  model.options.gravity.setZero();
  model.options.dt = dt;
  model.actuator.kp.setZero();
  model.actuator.kd.setZero();
  return model;
}

// One classical Runge-Kutta step of the continuous dynamics (ABA) with the quaternion treated as
// a vector (qdot = quat * (0, w) / 2), renormalised after the step.
void Rk4Step(const Model& model, Data* data, double h) {
  auto derivative = [&](const VecQ& q, const VecV& v, VecQ* qdot, VecV* vdot) {
    data->q = q;
    data->v = v;
    ForwardKinematics(model, data);
    *vdot = Aba(model, data, VecV::Zero());
    const Eigen::Quaterniond quat(q[3], q[4], q[5], q[6]);
    qdot->head<3>() = quat * Vec3(v.head<3>());
    const Eigen::Quaterniond w(0.0, v[3], v[4], v[5]);
    const Eigen::Quaterniond dquat = quat * w;
    (*qdot)[3] = 0.5 * dquat.w();
    qdot->segment<3>(4) = 0.5 * dquat.vec();
    qdot->tail<kNumJoints>() = v.tail<kNumJoints>();
  };
  const VecQ q0 = data->q;
  const VecV v0 = data->v;
  VecQ k1q, k2q, k3q, k4q;
  VecV k1v, k2v, k3v, k4v;
  derivative(q0, v0, &k1q, &k1v);
  derivative(q0 + 0.5 * h * k1q, v0 + 0.5 * h * k1v, &k2q, &k2v);
  derivative(q0 + 0.5 * h * k2q, v0 + 0.5 * h * k2v, &k3q, &k3v);
  derivative(q0 + h * k3q, v0 + h * k3v, &k4q, &k4v);
  data->q = q0 + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
  data->v = v0 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
  data->q.segment<4>(3).normalize();
}

// Check 4a: the engine's dynamics conserve linear and angular momentum in free flight. Integrated
// with RK4 (the dynamics, not the first-order step, is under test here): 1e-9 relative over 1 s.
TEST(StepTest, FreeFlightDynamicsConserveMomentum) {
  const Model model = FreeFloating(1e-3);
  Data data(model);
  std::mt19937_64 rng(5);
  data.q = testing::RandomConfiguration(model, &rng);
  data.v = testing::RandomVelocity(&rng, 1.0);
  const Force h0 = WorldMomentum(model, &data);
  for (int i = 0; i < 1000; ++i) Rk4Step(model, &data, 1e-3);
  const Force h1 = WorldMomentum(model, &data);
  EXPECT_LT((h1.lin - h0.lin).norm(), 1e-9 * h0.lin.norm());
  EXPECT_LT((h1.ang - h0.ang).norm(), 1e-9 * h0.ang.norm());
}

// Check 4b: Step itself in free flight at dt = 1e-4 over 1 s: kinetic energy drifts less than 1e-4
// relative and momentum stays within the first-order error of semi-implicit Euler.
TEST(StepTest, FreeFlightStepConservesEnergyAndMomentum) {
  const Model model = FreeFloating(1e-4);
  Data data(model);
  std::mt19937_64 rng(6);
  data.q = testing::RandomConfiguration(model, &rng);
  data.v = testing::RandomVelocity(&rng, 1.0);
  const double e0 = testing::KineticEnergy(model, &data);
  const Force h0 = WorldMomentum(model, &data);
  double max_drift = 0.0;
  for (int i = 0; i < 10000; ++i) {
    Step(model, &data);
    if (i % 100 == 99)
      max_drift = std::max(max_drift, std::abs(testing::KineticEnergy(model, &data) - e0));
  }
  EXPECT_LT(max_drift, 1e-4 * e0);
  const Force h1 = WorldMomentum(model, &data);
  EXPECT_LT((h1.lin - h0.lin).norm(), 1e-4 * h0.lin.norm());
  EXPECT_LT((h1.ang - h0.ang).norm(), 1e-4 * h0.ang.norm());
}

// Check 5: in free fall the centre of mass accelerates at g, whatever the joints do.
TEST(StepTest, FreeFallCentreOfMassAcceleratesAtG) {
  Model model = robots::AnymalC();
  model.options.dt = 1e-3;
  Data data(model);
  std::mt19937_64 rng(8);
  data.q = testing::RandomConfiguration(model, &rng);
  data.v = testing::RandomVelocity(&rng, 1.0);
  data.q_target = model.q_stand;  // PD active: internal forces only
  // COM acceleration of the continuous dynamics under random joint torques (internal forces).
  ForwardKinematics(model, &data);
  VecV tau = VecV::Zero();
  tau.tail<kNumJoints>() = testing::RandomForce(&rng).tail<kNumJoints>();
  Aba(model, &data, tau);
  Vec3 a_com = Vec3::Zero();
  for (int b = 0; b < kNumBodies; ++b) {
    const Motion& a = data.a_body[b];  // gravity-free spatial acceleration in W (see aba.h)
    const Motion v = data.X_WB[b].Act(data.v_body[b]);
    const Vec3 c = data.X_WB[b].ActPoint(model.inertia[b].Com());
    // Classical acceleration of the body-fixed point c: a_lin + a_ang x c + w x (v_lin + w x c).
    a_com += model.inertia[b].mass * (a.lin + a.ang.cross(c) + v.ang.cross(v.lin + v.ang.cross(c)));
  }
  // Gravity-free: internal forces alone leave the centre of mass unaccelerated.
  EXPECT_LT((a_com / model.TotalMass()).norm(), 1e-10);

  // And through Step over 0.5 s: c(t) = c0 + cdot0 t + g t^2 / 2 up to the first-order error of
  // semi-implicit Euler, which shrinks in proportion to dt.
  auto fall_error = [&](double dt) {
    Model m = model;
    m.options.dt = dt;
    Data fall(m);
    fall.q = data.q;
    fall.v = data.v;
    const Vec3 c0 = CentreOfMass(m, &fall);
    const Vec3 cdot0 = WorldMomentum(m, &fall).lin / m.TotalMass();
    const int steps = static_cast<int>(std::lround(0.5 / dt));
    for (int i = 0; i < steps; ++i) Step(m, &fall);
    const double t = steps * dt;
    return (CentreOfMass(m, &fall) - (c0 + cdot0 * t + 0.5 * m.options.gravity * t * t)).norm();
  };
  const double coarse = fall_error(1e-3);
  const double fine = fall_error(1e-4);
  std::printf("free fall: COM error after 0.5 s %.3g m at dt 1e-3, %.3g m at dt 1e-4\n", coarse,
              fine);
  EXPECT_LT(fine, 2e-3);
  EXPECT_LT(fine, 0.2 * coarse);
}

// Implicit PD is a consistent discretisation: at a small dt it tracks the explicit PD step.
TEST(StepTest, ImplicitPdMatchesExplicitPdAtSmallDt) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  model.options.dt = 1e-5;
  Data implicit(model);
  std::mt19937_64 rng(9);
  implicit.q = testing::RandomConfiguration(model, &rng);
  implicit.v = testing::RandomVelocity(&rng, 0.5);
  implicit.q_target = implicit.q.tail<kNumJoints>() + 0.05 * VecJ::Ones();
  Data explicit_pd = implicit;
  for (int i = 0; i < 2000; ++i) {  // 20 ms
    Step(model, &implicit);
    // Explicit reference: tau = kp (q* - q) + kd (0 - qd) held over the step.
    ForwardKinematics(model, &explicit_pd);
    const VecJ qj = explicit_pd.q.tail<kNumJoints>();
    const VecJ qd = explicit_pd.v.tail<kNumJoints>();
    VecV tau = VecV::Zero();
    tau.tail<kNumJoints>() = model.actuator.kp.cwiseProduct(explicit_pd.q_target - qj) -
                             model.actuator.kd.cwiseProduct(qd);
    explicit_pd.v += model.options.dt * Aba(model, &explicit_pd, tau);
    Integrate(model, &explicit_pd);
  }
  EXPECT_LT((implicit.q - explicit_pd.q).norm(), 1e-4);
  EXPECT_LT((implicit.v - explicit_pd.v).norm(), 1e-2);
  EXPECT_GT((implicit.q.tail<kNumJoints>() - implicit.q_target).norm(), 0.0);
}

// Implicit PD with Kp 80 and Kd 2 settles at dt = 5 ms, the control-rate step of the task.
TEST(StepTest, ImplicitPdIsStableAtControlTimestep) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  model.options.dt = 5e-3;
  Data data(model);
  data.q_target = model.q_stand + 0.2 * VecJ::Ones();
  for (int i = 0; i < 600; ++i) Step(model, &data);  // 3 s
  ASSERT_TRUE(data.q.allFinite());
  EXPECT_LT((data.q.tail<kNumJoints>() - data.q_target).norm(), 1e-3);
  EXPECT_LT(data.v.tail<kNumJoints>().norm(), 1e-3);
}

// Torques never exceed the limit, and a joint asked for far more gets exactly the limit.
TEST(StepTest, MotorTorqueSaturatesAtLimit) {
  Model model = robots::AnymalC();
  Data data(model);
  data.q_target = model.q_stand;
  data.q_target[2] += 3.0;   // LF_KFE: kp * 3 = 240 N m requested
  data.q_target[5] -= 0.05;  // RF_KFE: 4 N m, well inside
  Step(model, &data);
  EXPECT_DOUBLE_EQ(data.tau_motor[2], model.torque_limit[2]);
  EXPECT_LT(std::abs(data.tau_motor[5]), model.torque_limit[5]);
  std::mt19937_64 rng(10);
  for (int i = 0; i < 200; ++i) {
    for (int j = 0; j < kNumJoints; ++j) {
      data.q_target[j] = std::uniform_real_distribution<double>(-3.0, 3.0)(rng);
    }
    Step(model, &data);
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_LE(std::abs(data.tau_motor[j]), model.torque_limit[j] * (1.0 + 1e-12));
    }
  }
}

// The torque-speed envelope: a joint driven in the direction it already turns at half its
// velocity limit gets at most half the torque; braking gets all of it; at the velocity limit a
// driving joint gets none.
TEST(StepTest, MotorTorqueFollowsTorqueSpeedEnvelope) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  const double limit = model.torque_limit[2], vmax = model.velocity_limit[2];
  EXPECT_DOUBLE_EQ(AvailableTorque(limit, vmax, 0.5 * vmax, 1.0), 0.5 * limit);
  EXPECT_DOUBLE_EQ(AvailableTorque(limit, vmax, 0.5 * vmax, -1.0), limit);
  EXPECT_DOUBLE_EQ(AvailableTorque(limit, vmax, 1.2 * vmax, 1.0), 0.0);
  for (const double direction : {1.0, -1.0}) {
    Data data(model);
    data.v[6 + 2] = direction * 0.5 * vmax;  // LF_KFE turning
    data.q_target = data.q.tail<kNumJoints>();
    data.q_target[2] += direction * 3.0;  // and asked for 240 N m further the same way
    Step(model, &data);
    EXPECT_NEAR(data.tau_motor[2], direction * 0.5 * limit, 1e-9);
    data = Data(model);
    data.v[6 + 2] = -direction * 0.5 * vmax;  // turning the other way: braking
    data.q_target = data.q.tail<kNumJoints>();
    data.q_target[2] += direction * 3.0;
    Step(model, &data);
    EXPECT_NEAR(data.tau_motor[2], direction * limit, 1e-9);
  }
}

// The reported motor torque is the one that was applied: M vdot + b = tau.
TEST(StepTest, ReportedTorqueIsConsistentWithAcceleration) {
  Model model = robots::AnymalC();
  Data data(model);
  std::mt19937_64 rng(13);
  data.q = testing::RandomConfiguration(model, &rng);
  data.v = testing::RandomVelocity(&rng);
  data.q_target = data.q.tail<kNumJoints>() + 0.3 * VecJ::Ones();
  Step(model, &data);
  // data.M and data.bias are those of the start-of-step state.
  const VecV residual = data.M * data.vdot + data.bias - data.tau;
  EXPECT_LT(residual.norm(), 1e-9 * data.bias.norm());
}

// Check 8: Step performs no heap allocation.
TEST(StepTest, StepDoesNotAllocate) {
  const Model model = robots::AnymalC();
  Data data(model);
  Step(model, &data);
  const testing::AllocationScope scope;
  for (int i = 0; i < 100; ++i) Step(model, &data);
  EXPECT_EQ(scope.Count(), 0);
}

// The counter itself sees allocations, so the test above can fail.
TEST(StepTest, AllocationCounterCountsAllocations) {
  const testing::AllocationScope scope;
  auto p = std::make_unique<Data>(robots::AnymalC());
  EXPECT_GE(scope.Count(), 1);
}

}  // namespace
}  // namespace springbok::engine
