#include "learning/env/rewards.h"

#include <gtest/gtest.h>

#include <cmath>

#include "learning/env/locomotion_env.h"

namespace springbok::env {
namespace {

using engine::Vec3;
using engine::VecJ;

// Each term on hand-picked inputs, against numbers worked out by hand.
TEST(RewardsTest, TermsEqualHandComputedValues) {
  RewardConfig c;  // sigma_lin = sigma_yaw = 0.25, soft speed limit 0.9
  RewardInputs in;
  in.command = Vec3(1.0, 0.0, 0.5);
  in.v_B = Vec3(0.5, 0.5, 0.1);   // |dv_xy|^2 = 0.5
  in.w_B = Vec3(0.2, -0.1, 0.0);  // yaw error 0.5
  in.targets[0] = VecJ::Constant(0.3);
  in.targets[1] = VecJ::Constant(0.1);
  in.targets[2] = VecJ::Constant(0.0);  // 0.3 - 0.2 + 0 = 0.1 per joint -> 12 * 0.01
  in.torque_sq = 1234.5;
  in.qd = VecJ::Zero();
  in.qd[3] = 7.0;   // 7.0 - 6.75 = 0.25 over
  in.qd[7] = -8.0;  // 1.25 over
  in.velocity_limit = VecJ::Constant(7.5);
  in.contact = {true, false, true, false};
  in.foot_vel_W = {Vec3(0.1, 0.2, 0.5), Vec3(3, 3, 3), Vec3(-0.3, 0.0, 0.0), Vec3(3, 3, 3)};
  const RewardTerms t = ComputeRewardTerms(c, in);
  EXPECT_NEAR(t.tracking_lin_vel, std::exp(-2.0), 1e-15);
  EXPECT_NEAR(t.tracking_yaw_rate, std::exp(-1.0), 1e-15);
  EXPECT_NEAR(t.lin_vel_z, 0.01, 1e-15);
  EXPECT_NEAR(t.ang_vel_xy, 0.05, 1e-15);
  EXPECT_NEAR(t.target_acceleration, 0.12, 1e-14);
  EXPECT_EQ(t.torque, 1234.5);
  EXPECT_NEAR(t.joint_speed_limit, 1.5, 1e-14);
  EXPECT_NEAR(t.foot_slip, 0.05 + 0.09, 1e-15);
  // Weighted: dt * sum w_i term_i with the defaults.
  const double by_hand =
      0.02 * (1.0 * std::exp(-2.0) + 0.5 * std::exp(-1.0) - 2.0 * 0.01 - 0.05 * 0.05 - 0.01 * 0.12 -
              1e-5 * 1234.5 - 1.0 * 1.5 - 0.1 * 0.14);
  ASSERT_LT(by_hand, 0.0);
  EXPECT_EQ(WeightedReward(c, t, 0.02), 0.0);  // only_positive by default
  c.only_positive = false;
  EXPECT_NEAR(WeightedReward(c, t, 0.02), by_hand, 1e-15);
  in.qd.setZero();  // no speed penalty: a positive sum passes unclipped
  c.only_positive = true;
  const RewardTerms t2 = ComputeRewardTerms(c, in);
  EXPECT_NEAR(WeightedReward(c, t2, 0.02), by_hand + 0.02 * 1.5, 1e-15);
}

// CoTr of a constructed trajectory: constant torques of 10 N m on all 12 joints for 2 s of 5 ms
// steps (400 steps), 1.5 m walked in 100 policy steps, a 50 kg robot:
// sum tau^2 dt = 12 * 100 * 2 = 2400; CoTr = 2400 / (50 * 9.81 * 1.5).
TEST(RewardsTest, CostOfTorqueOfConstructedTrajectory) {
  EpisodeAccumulator acc;
  EXPECT_TRUE(std::isinf(acc.CostOfTorque(50.0)));
  VecJ tau = VecJ::Constant(10.0);
  tau[4] = -10.0;
  for (int k = 0; k < 400; ++k) acc.AddPhysicsStep(tau, 0.005);
  for (int k = 0; k < 100; ++k) acc.AddPolicyStep(0.015, 0.2 + 0.002 * k, -0.1);
  EXPECT_NEAR(acc.torque_sq_dt, 2400.0, 1e-9);
  EXPECT_NEAR(acc.distance, 1.5, 1e-12);
  EXPECT_NEAR(acc.CostOfTorque(50.0), 2400.0 / (50.0 * 9.81 * 1.5), 1e-12);
  EXPECT_EQ(acc.peak_torque, 10.0);
  EXPECT_EQ(acc.peak_torque_joint, VecJ::Constant(10.0));
  EXPECT_NEAR(acc.MeanTrackingError(), 0.2 + 0.002 * 49.5, 1e-12);
  EXPECT_NEAR(acc.reward_sum, -10.0, 1e-12);
}

// In the environment (one physics step per policy step, so every torque is visible): the
// accumulated sum of tau_motor^2 dt, the distance and the reward equal what we recompute from
// the simulated trajectory.
TEST(RewardsTest, EnvironmentMetricsMatchTrajectory) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 1;
  c.substeps = 1;
  c.history.delay_1 = 0.005;
  c.history.delay_2 = 0.01;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(12, &out);
  nn::Matrix act = nn::Matrix::Zero(1, kActionDim);
  double tau_sq_dt = 0.0, distance = 0.0;
  VecJ peak = VecJ::Zero();
  Eigen::Vector3d p = env.data(0).q.head<3>();
  VecJ prev1 = env.data(0).q_target, prev2 = prev1;
  for (int t = 0; t < 150; ++t) {
    for (int k = 0; k < kActionDim; ++k) act(0, k) = 0.3f * std::sin(0.1f * t + k);
    env.Step(act, &out);
    ASSERT_EQ(out.dones[0], 0);
    const engine::Data& d = env.data(0);
    tau_sq_dt += d.tau_motor.squaredNorm() * c.physics_dt;
    distance += (d.q.head<2>() - p.head<2>()).norm();
    p = d.q.head<3>();
    // Reward by hand from the state.
    const EnvState& s = env.state(0);
    const RewardConfig& w = c.rewards;
    const Vec3 v = d.v.head<3>(), om = d.v.segment<3>(3);
    double slip = 0.0;
    for (int l = 0; l < 4; ++l) {
      const Vec3 vf =
          d.J_foot_base[l] * d.v.head<6>() + d.J_foot_leg[l] * d.v.segment<3>(6 + 3 * l);
      if (d.foot_contact[l]) slip += vf.x() * vf.x() + vf.y() * vf.y();
    }
    double over = 0.0;
    for (int j = 0; j < 12; ++j) over += std::max(std::abs(d.v[6 + j]) - 0.9 * 7.5, 0.0);
    const double r_sum =
        c.policy_dt() *
        (w.tracking_lin_vel *
             std::exp(-(std::pow(s.command.x() - v.x(), 2) + std::pow(s.command.y() - v.y(), 2)) /
                      w.sigma_lin) +
         w.tracking_yaw_rate * std::exp(-std::pow(s.command.z() - om.z(), 2) / w.sigma_yaw) +
         w.lin_vel_z * v.z() * v.z() + w.ang_vel_xy * (om.x() * om.x() + om.y() * om.y()) +
         w.target_acceleration * (d.q_target - 2 * prev1 + prev2).squaredNorm() +
         w.torque * d.tau_motor.squaredNorm() + w.joint_speed_limit * over + w.foot_slip * slip);
    const double r = w.only_positive ? std::max(r_sum, 0.0) : r_sum;
    peak = peak.cwiseMax(d.tau_motor.cwiseAbs());
    EXPECT_NEAR(out.rewards[0], r, 1e-6 + 1e-6 * std::abs(r)) << "step " << t;
    prev2 = prev1;
    prev1 = d.q_target;
  }
  const EpisodeAccumulator& m = env.state(0).metrics;
  EXPECT_NEAR(m.torque_sq_dt, tau_sq_dt, 1e-9 * tau_sq_dt);
  EXPECT_NEAR(m.distance, distance, 1e-12);
  EXPECT_GT(distance, 0.0);
  EXPECT_EQ(m.peak_torque_joint, peak);
  EXPECT_EQ(m.peak_torque, peak.maxCoeff());
  EXPECT_NEAR(m.CostOfTorque(env.model(0).TotalMass()),
              tau_sq_dt / (env.model(0).TotalMass() * 9.81 * distance), 1e-9);
}

}  // namespace
}  // namespace springbok::env
