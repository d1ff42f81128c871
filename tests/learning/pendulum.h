// Test task: pendulum swing-up with a torque limit (the classic Gym Pendulum-v1 dynamics).
//
//   theta_dot <- clip(theta_dot + (3 g / (2 l) sin(theta) + 3 / (m l^2) u) dt, -8, 8)
//   theta     <- theta + theta_dot dt,       u = 2 clip(action, -1, 1)  (|u| <= 2 N m)
//   cost = angle(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2,  r = -cost * reward_scale
// with g = 10, m = l = 1, dt = 0.05, theta = 0 upright; the torque limit is too small to lift the
// pendulum directly, so it must swing. Episodes start at theta ~ U(-pi, pi), theta_dot ~ U(-1, 1)
// and end by the time limit (200 steps). Observation [cos theta, sin theta, theta_dot];
// privileged observation [angle(theta), theta_dot].
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "learning/ppo/vec_env.h"

namespace springbok::testing {

class PendulumEnv : public ppo::VecEnv {
 public:
  static constexpr int kEpisodeLength = 200;

  PendulumEnv(int num_envs, double reward_scale) : reward_scale_(reward_scale) {
    spec_.num_envs = num_envs;
    spec_.obs_dim = 3;
    spec_.privileged_dim = 2;
    spec_.action_dim = 1;
    spec_.metric_names = {"return_unscaled"};
    theta_.resize(num_envs);
    theta_dot_.resize(num_envs);
    cost_sum_.resize(num_envs);
    t_.resize(num_envs);
    rng_.resize(num_envs);
  }
  const ppo::VecEnvSpec& spec() const override { return spec_; }

  /// Angle wrapped to [-pi, pi).
  static double Wrap(double a) {
    return std::fmod(
               std::fmod(a + std::numbers::pi, 2.0 * std::numbers::pi) + 2.0 * std::numbers::pi,
               2.0 * std::numbers::pi) -
           std::numbers::pi;
  }
  /// One step of the dynamics; returns the cost.
  static double Dynamics(double u, double* theta, double* theta_dot) {
    constexpr double g = 10.0, m = 1.0, l = 1.0, dt = 0.05;
    const double a = Wrap(*theta);
    const double cost = a * a + 0.1 * *theta_dot * *theta_dot + 0.001 * u * u;
    *theta_dot = std::clamp(
        *theta_dot + (3.0 * g / (2.0 * l) * std::sin(*theta) + 3.0 / (m * l * l) * u) * dt, -8.0,
        8.0);
    *theta += *theta_dot * dt;
    return cost;
  }
  static double Torque(float action) {
    return 2.0 * std::clamp(static_cast<double>(action), -1.0, 1.0);
  }

  void Reset(std::uint64_t seed, ppo::VecEnvOutput* out) override {
    for (int e = 0; e < spec_.num_envs; ++e) {
      rng_[e].seed(seed * 7919ULL + static_cast<std::uint64_t>(e));
      StartEpisode(e);
    }
    out->ClearStepResults();
    Write(out);
  }

  void Step(const nn::Matrix& actions, ppo::VecEnvOutput* out) override {
    out->episodes.clear();
    for (int e = 0; e < spec_.num_envs; ++e) {
      const double cost = Dynamics(Torque(actions(e, 0)), &theta_[e], &theta_dot_[e]);
      cost_sum_[e] += cost;
      out->rewards[e] = static_cast<float>(-cost * reward_scale_);
      t_[e] += 1;
      const bool time_out = t_[e] >= kEpisodeLength;
      out->dones[e] = time_out ? 1 : 0;
      out->time_outs[e] = time_out ? 1 : 0;
      if (time_out) {
        out->episodes.push_back({e, {-cost_sum_[e]}});
        StartEpisode(e);
      }
    }
    Write(out);
  }

  void SaveState(std::string* bytes) const override {
    std::ostringstream s;
    s.precision(17);
    for (int e = 0; e < spec_.num_envs; ++e) {
      s << theta_[e] << ' ' << theta_dot_[e] << ' ' << cost_sum_[e] << ' ' << t_[e] << ' '
        << rng_[e] << ' ';
    }
    *bytes += s.str();
  }
  void LoadState(const std::string& bytes) override {
    std::istringstream s(bytes);
    for (int e = 0; e < spec_.num_envs; ++e) {
      s >> theta_[e] >> theta_dot_[e] >> cost_sum_[e] >> t_[e] >> rng_[e];
    }
    if (!s) throw std::runtime_error("PendulumEnv::LoadState: bad state");
  }

 private:
  void StartEpisode(int e) {
    std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
    std::uniform_real_distribution<double> rate(-1.0, 1.0);
    theta_[e] = angle(rng_[e]);
    theta_dot_[e] = rate(rng_[e]);
    cost_sum_[e] = 0.0;
    t_[e] = 0;
  }
  void Write(ppo::VecEnvOutput* out) const {
    for (int e = 0; e < spec_.num_envs; ++e) {
      out->obs(e, 0) = static_cast<float>(std::cos(theta_[e]));
      out->obs(e, 1) = static_cast<float>(std::sin(theta_[e]));
      out->obs(e, 2) = static_cast<float>(theta_dot_[e]);
      out->privileged(e, 0) = static_cast<float>(Wrap(theta_[e]));
      out->privileged(e, 1) = static_cast<float>(theta_dot_[e]);
    }
  }

  double reward_scale_;
  ppo::VecEnvSpec spec_;
  std::vector<double> theta_, theta_dot_, cost_sum_;
  std::vector<int> t_;
  std::vector<std::mt19937_64> rng_;
};

}  // namespace springbok::testing
