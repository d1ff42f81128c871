#include "learning/env/rewards.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace springbok::env {

RewardTerms ComputeRewardTerms(const RewardConfig& c, const RewardInputs& in) {
  RewardTerms t;
  const double lin_err_sq = (in.command.head<2>() - in.v_B.head<2>()).squaredNorm();
  const double yaw_err = in.command.z() - in.w_B.z();
  t.tracking_lin_vel = std::exp(-lin_err_sq / c.sigma_lin);
  t.tracking_yaw_rate = std::exp(-yaw_err * yaw_err / c.sigma_yaw);
  t.lin_vel_z = in.v_B.z() * in.v_B.z();
  t.ang_vel_xy = in.w_B.x() * in.w_B.x() + in.w_B.y() * in.w_B.y();
  t.target_acceleration = (in.targets[0] - 2.0 * in.targets[1] + in.targets[2]).squaredNorm();
  t.torque = in.torque_sq;
  t.joint_speed_limit =
      (in.qd.cwiseAbs() - c.soft_speed_limit * in.velocity_limit).cwiseMax(0.0).sum();
  for (int l = 0; l < engine::kNumLegs; ++l) {
    if (in.contact[l]) t.foot_slip += in.foot_vel_W[l].head<2>().squaredNorm();
  }
  return t;
}

double WeightedReward(const RewardConfig& c, const RewardTerms& t, double dt_policy) {
  const double sum = c.tracking_lin_vel * t.tracking_lin_vel +
                     c.tracking_yaw_rate * t.tracking_yaw_rate + c.lin_vel_z * t.lin_vel_z +
                     c.ang_vel_xy * t.ang_vel_xy + c.target_acceleration * t.target_acceleration +
                     c.torque * t.torque + c.joint_speed_limit * t.joint_speed_limit +
                     c.foot_slip * t.foot_slip;
  return dt_policy * (c.only_positive ? std::max(sum, 0.0) : sum);
}

void EpisodeAccumulator::AddPhysicsStep(const engine::VecJ& tau, double dt) {
  torque_sq_dt += tau.squaredNorm() * dt;
  peak_torque_joint = peak_torque_joint.cwiseMax(tau.cwiseAbs());
  peak_torque = peak_torque_joint.maxCoeff();
}

void EpisodeAccumulator::AddPolicyStep(double horizontal_displacement, double tracking_error,
                                       double reward) {
  distance += horizontal_displacement;
  tracking_error_sum += tracking_error;
  reward_sum += reward;
  ++policy_steps;
}

double EpisodeAccumulator::CostOfTorque(double total_mass) const {
  constexpr double kG = 9.81;
  if (!(distance > 0.0)) return std::numeric_limits<double>::infinity();
  return torque_sq_dt / (total_mass * kG * distance);
}

double EpisodeAccumulator::MeanTrackingError() const {
  return policy_steps > 0 ? tracking_error_sum / policy_steps : 0.0;
}

}  // namespace springbok::env
