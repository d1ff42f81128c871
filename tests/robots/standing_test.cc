// The standing robot: placement on a terrain, the static holding torques against the full
// simulation, and the parallel-elastic knee in the step (check 5 of the robots issue: a
// gravity-compensating cam takes the knee load off the motors).
#include "robots/standing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "engine/kinematics.h"
#include "engine/step.h"
#include "robots/anymal_c.h"
#include "robots/cam_knee.h"
#include "terrains/generators.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/mechanics.h"

namespace springbok::robots {
namespace {

using engine::Data;
using engine::kNumJoints;
using engine::kNumLegs;
using engine::Model;
using engine::VecJ;

constexpr int Kfe(int leg) { return engine::kJointsPerLeg * leg + 2; }

terrains::Heightfield Ground(terrains::TerrainType type, double difficulty = 0.0) {
  terrains::GeneratorParams params;
  params.difficulty = difficulty;
  return terrains::Generate(type, params);
}

TEST(StandingTest, PlaceStandingTouchesTheGround) {
  const Model model = AnymalC();
  for (const auto type : {terrains::TerrainType::kFlat, terrains::TerrainType::kRough}) {
    const terrains::Heightfield ground = Ground(type, 1.0);
    Data d(model);
    d.v.setConstant(1.0);
    PlaceStanding(model, ground, 4.1, 3.9, &d);
    EXPECT_EQ(d.v.norm(), 0.0);
    EXPECT_EQ(d.q[0], 4.1);
    EXPECT_EQ(d.q[1], 3.9);
    double min_gap = 1e9;
    for (const engine::Vec3& p : d.p_WF) {
      const double gap = p.z() - model.foot_radius - ground.Height(p.x(), p.y());
      EXPECT_GE(gap, -1e-12);
      min_gap = std::min(min_gap, gap);
    }
    EXPECT_NEAR(min_gap, 0.0, 1e-12);  // the foot on the highest ground touches
  }
  const terrains::Heightfield flat = Ground(terrains::TerrainType::kFlat);
  Data d(model);
  PlaceStanding(model, flat, 4.0, 4.0, &d);
  EXPECT_NEAR(d.q[2] - flat.Height(4.0, 4.0), StandingBaseHeight(model), 1e-12);
  EXPECT_GT(StandingBaseHeight(model), 0.4);  // ANYmal C stands about half a metre tall
  EXPECT_LT(StandingBaseHeight(model), 0.7);
}

// A robot settled on flat ground under PD holds itself with the static torques of its pose. The
// ground is frictionless, so that the foot forces are vertical as StaticStandingTorque() assumes
// (with friction, the stance sags into splayed feet held by internal horizontal forces). The pose
// sags from q_stand by about tau / Kp, so the torques are compared at the settled pose.
TEST(StandingTest, StaticTorqueMatchesSettledSimulation) {
  Model model = AnymalC();
  model.actuator.kp.setConstant(500.0);  // a small sag: no body touches the ground
  model.actuator.kd.setConstant(20.0);   // settle the lightly damped stance mode quickly
  const terrains::Heightfield ground = Ground(terrains::TerrainType::kFlat);
  Data d(model);
  PlaceStanding(model, ground, 4.0, 4.0, &d);
  d.foot_friction.fill(0.0);
  for (int i = 0; i < 600; ++i) engine::Step(model, ground, &d);
  ASSERT_LT(d.v.norm(), 1e-3);
  const VecJ expected = StaticStandingTorque(model, d.q.tail<kNumJoints>());
  for (int l = 0; l < kNumLegs; ++l) {
    std::printf("leg %d KFE: simulated %.3f N m, static %.3f N m\n", l, d.tau_motor[Kfe(l)],
                expected[Kfe(l)]);
    // Level base and a symmetric stance, so the weight is shared nearly equally.
    EXPECT_NEAR(d.tau_motor[Kfe(l)], expected[Kfe(l)], 0.05 * std::abs(expected[Kfe(l)]));
  }
}

// The spring's torque reaches the step: tau_spring is the table's torque on the KFE (in joint
// coordinates, through the flexion sign) and nothing elsewhere, and it is part of tau_passive.
TEST(StandingTest, KneeSpringTorqueEntersTheStep) {
  const Model model = AnymalC();
  const CamKneeParams params;
  const CamDesign design = PaperCamDesign();
  const CamKneeTable table(params, design);
  Data d(model);
  SetCamDesign(params, design, &d);
  d.q[2] = 1.0;
  d.q_target = model.q_stand;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int j = 0; j < kNumJoints; ++j) d.v[6 + j] = u(rng);
  engine::Step(model, &d);  // in the air: no contacts, joint limits out of reach
  for (int j = 0; j < kNumJoints; ++j) {
    if (j % 3 != 2) {
      EXPECT_EQ(d.tau_spring[j], 0.0) << "joint " << j;
      continue;
    }
    const int l = j / 3;
    const double sign = model.knee_flexion_sign[l];
    // Linearised over the step, so it equals the end-of-step torque to second order in dt.
    const double end = sign * table.Torque(KneeFlexion(d.q[7 + j], sign));
    EXPECT_NEAR(d.tau_spring[j], end, 0.01 * std::abs(end) + 1e-3) << "joint " << j;
    EXPECT_LT(std::abs(d.tau_spring[j]), 200.0);
    EXPECT_NE(d.tau_spring[j], 0.0);
  }
  EXPECT_NEAR((d.tau_passive - d.tau_spring).norm(), 0.0, 1e-12);  // ANYmal C has no damping
}

// In free flight without gravity or actuation, the springs are conservative: kinetic + spring
// energy is constant up to the integrator's O(dt) error. The worst deviation over 0.5 s halves
// when dt halves; a torque that is not -dE/dq of the spring (a wrong sign, flexion sign or factor)
// breaks that convergence.
TEST(StandingTest, KneeSpringsConserveEnergyInFreeFlight) {
  const CamKneeParams params;
  CamDesign design;
  design.a = 0.07;
  design.b = 0.05;
  design.phi0 = 0.3;
  design.q_bar = 0.2;  // the knees start at 0.8 rad: stretched springs
  const CamKneeTable table(params, design);
  auto worst_drift = [&](double dt) {
    Model model = AnymalC();
    model.options.gravity.setZero();
    model.options.dt = dt;
    model.actuator.kp.setZero();
    model.actuator.kd.setZero();
    model.q_lower.setConstant(-1e3);
    model.q_upper.setConstant(1e3);
    Data d(model);
    SetCamDesign(params, design, &d);
    auto energy = [&](Data* s) {
      double e = testing::KineticEnergy(model, s);
      for (int l = 0; l < kNumLegs; ++l) {
        e += table.Evaluate(KneeFlexion(s->q[7 + Kfe(l)], model.knee_flexion_sign[l])).energy;
      }
      return e;
    };
    const double e0 = energy(&d);
    EXPECT_GT(e0, 1.0);
    double worst = 0.0;
    double max_speed = 0.0;
    for (int i = 0; i < static_cast<int>(std::lround(0.5 / dt)); ++i) {
      engine::Step(model, &d);
      worst = std::max(worst, std::abs(energy(&d) - e0) / e0);
      max_speed = std::max(max_speed, d.v.tail<kNumJoints>().cwiseAbs().maxCoeff());
    }
    EXPECT_GT(max_speed, 1.0);  // the knees swung through a range of flexion
    return worst;
  };
  const double coarse = worst_drift(1e-4);
  const double fine = worst_drift(5e-5);
  std::printf(
      "kinetic + spring energy, worst relative error over 0.5 s: %.3g (dt 1e-4), %.3g (dt "
      "5e-5), ratio %.3f\n",
      coarse, fine, fine / coarse);
  EXPECT_LT(coarse, 2e-2);
  EXPECT_NEAR(fine / coarse, 0.5, 0.1);
}

// Check 5: with the first-principles circular cam, the standing robot's knee motors carry much
// less torque than on the rigid baseline, in the full simulation on flat ground.
TEST(StandingTest, GravityCompensatingCamReducesKneeMotorTorque) {
  Model model = AnymalC();
  const CamKneeParams params;
  const CamDesign cam = FirstPrinciplesCamDesign(model, params, model.q_stand);
  std::printf("first-principles cam for ANYmal C standing: r = %.4f m\n", cam.a);
  ASSERT_TRUE(IsFeasibleCamDesign(params, cam));
  const terrains::Heightfield ground = Ground(terrains::TerrainType::kFlat);
  auto knee_motor_torque = [&](const CamDesign& design) {
    Model settle = model;
    settle.actuator.kd.setConstant(20.0);
    Data d(model);
    SetCamDesign(params, design, &d);
    PlaceStanding(model, ground, 4.0, 4.0, &d);
    for (int i = 0; i < 300; ++i) engine::Step(settle, ground, &d);
    double sum = 0.0;  // mean |tau_motor| of the knees over 1 s with the default gains
    for (int i = 0; i < 200; ++i) {
      engine::Step(model, ground, &d);
      for (int l = 0; l < kNumLegs; ++l) sum += std::abs(d.tau_motor[Kfe(l)]) / (200 * kNumLegs);
    }
    EXPECT_LT(d.v.head<3>().norm(), 1e-2);  // still standing
    return sum;
  };
  const double rigid = knee_motor_torque(CamDesign{});
  const double pea = knee_motor_torque(cam);
  std::printf("mean |knee motor torque| standing: rigid %.3f N m, first-principles cam %.3f N m\n",
              rigid, pea);
  EXPECT_GT(rigid, 10.0);
  // The cam is sized for the frictionless static stance (vertical foot forces); on a floor with
  // friction the stance settles with splayed feet, so the spring does not cancel the load exactly
  // (measured: 16.4 -> 5.2 N m).
  EXPECT_LT(pea, 0.5 * rigid);
}

TEST(StandingTest, StepWithKneeSpringsDoesNotAllocate) {
  const Model model = AnymalC();
  const terrains::Heightfield ground = Ground(terrains::TerrainType::kFlat);
  Data d(model);
  SetCamDesign(CamKneeParams{}, PaperCamDesign(), &d);
  PlaceStanding(model, ground, 4.0, 4.0, &d);
  engine::Step(model, ground, &d);
  const testing::AllocationScope scope;
  for (int i = 0; i < 100; ++i) engine::Step(model, ground, &d);
  EXPECT_EQ(scope.Count(), 0);
}

}  // namespace
}  // namespace springbok::robots
