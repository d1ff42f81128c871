// Reward terms of the locomotion task (paper Sec. II-C3) and the per-episode metrics, as pure
// functions of the quantities they use, so tests can check them against hand computations.
//
//   r_t = dt_policy * sum_i w_i term_i      (weights w_i in RewardConfig, signs included;
//                                            max(., 0) with rewards.only_positive)
//   tracking_lin_vel    exp(-|c_xy - v_B_xy|^2 / sigma_lin)
//   tracking_yaw_rate   exp(-(c_yaw - w_B_z)^2 / sigma_yaw)
//   lin_vel_z           v_B_z^2
//   ang_vel_xy          w_B_x^2 + w_B_y^2
//   target_acceleration |q*_t - 2 q*_{t-1} + q*_{t-2}|^2
//   torque              sum_j tau_motor_j^2, averaged over the policy step's physics steps
//   joint_speed_limit   sum_j max(|qd_j| - soft qd_max_j, 0)
//   foot_slip           sum_l contact_l |v_WF_l xy|^2
//
// Metrics (paper Sec. II-B1): CoTr = sum_t sum_j tau_motor_j^2 dt / (m g ds) over the episode's
// physics steps, with m the robot's total mass (as randomised, payload included), g = 9.81 m/s^2
// and ds the horizontal distance walked (the base's path length in the x-y plane, summed per
// policy step); +inf when ds = 0. Tracking error: mean over policy steps of |c_xy - v_B_xy|
// (m/s). Peak torque: max_t,j |tau_motor_j| (N m).
#pragma once

#include <array>

#include "engine/model.h"
#include "learning/env/config.h"

namespace springbok::env {

struct RewardInputs {
  engine::Vec3 command = engine::Vec3::Zero();         ///< c_x, c_y (m/s), c_yaw (rad/s).
  engine::Vec3 v_B = engine::Vec3::Zero();             ///< base linear velocity in B (m/s).
  engine::Vec3 w_B = engine::Vec3::Zero();             ///< base angular velocity in B (rad/s).
  std::array<engine::VecJ, 3> targets;                 ///< q*_t, q*_{t-1}, q*_{t-2} (rad).
  double torque_sq = 0.0;                              ///< mean over substeps of sum_j tau_j^2.
  engine::VecJ qd = engine::VecJ::Zero();              ///< joint rates (rad/s).
  engine::VecJ velocity_limit = engine::VecJ::Zero();  ///< qd_max (rad/s).
  std::array<bool, engine::kNumLegs> contact{};        ///< foot in contact.
  std::array<engine::Vec3, engine::kNumLegs> foot_vel_W{};  ///< foot velocity in W (m/s).
};

/// The unweighted terms, named as in RewardConfig.
struct RewardTerms {
  double tracking_lin_vel = 0.0;
  double tracking_yaw_rate = 0.0;
  double lin_vel_z = 0.0;
  double ang_vel_xy = 0.0;
  double target_acceleration = 0.0;
  double torque = 0.0;
  double joint_speed_limit = 0.0;
  double foot_slip = 0.0;
};

/// The terms of one policy step (sigma_lin, sigma_yaw, soft_speed_limit from `config`).
RewardTerms ComputeRewardTerms(const RewardConfig& config, const RewardInputs& in);

/// r_t = dt_policy * sum_i w_i term_i, clipped at 0 from below if config.only_positive.
double WeightedReward(const RewardConfig& config, const RewardTerms& terms, double dt_policy);

/// Accumulates one episode's metrics. Plain data: it is part of the environment's saved state.
struct EpisodeAccumulator {
  double torque_sq_dt = 0.0;  ///< sum_t sum_j tau_j^2 dt (N^2 m^2 s).
  double distance = 0.0;      ///< horizontal path length (m).
  double tracking_error_sum = 0.0;
  double peak_torque = 0.0;                               ///< N m.
  engine::VecJ peak_torque_joint = engine::VecJ::Zero();  ///< per joint (N m).
  double reward_sum = 0.0;                                ///< undiscounted return.
  int policy_steps = 0;

  /// One physics step with motor torques tau (N m) over dt (s).
  void AddPhysicsStep(const engine::VecJ& tau, double dt);
  /// One policy step: horizontal base displacement dxy (m), tracking error |c_xy - v_xy|, reward.
  void AddPolicyStep(double horizontal_displacement, double tracking_error, double reward);
  /// CoTr = torque_sq_dt / (mass g distance); +inf if distance is 0.
  double CostOfTorque(double total_mass) const;
  /// Mean tracking error (m/s), 0 before the first policy step.
  double MeanTrackingError() const;
};

}  // namespace springbok::env
