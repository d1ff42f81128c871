// Test task: a noisy double integrator with quadratic cost, and its optimal policy by Riccati
// iteration (the known answer of lqr_test).
//
//   x = [p, v],  x_{t+1} = A x_t + B u_t + w_t,  A = [1 dt; 0 1],  B = [dt^2/2; dt],
//   w_t ~ N(0, sigma_w^2 I),  r_t = -(x_t^T Q x_t + u_t^T R u_t),  u_t = action.
//
// Episodes start from x_0 ~ U([-1, 1]^2) and end only by the time limit (time-out), so the
// discounted infinite-horizon problem is what PPO solves (with bootstrapping). The observation and
// the privileged observation are both x.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "learning/ppo/actor_critic.h"
#include "learning/ppo/vec_env.h"

namespace springbok::testing {

struct DoubleIntegratorParams {
  double dt = 0.1;
  Eigen::Matrix2d Q = Eigen::Vector2d(1.0, 0.1).asDiagonal();
  double R = 0.1;
  double noise_std = 0.01;  ///< sigma_w per state entry.
  int episode_length = 100;
};

inline Eigen::Matrix2d DiA(const DoubleIntegratorParams& p) {
  Eigen::Matrix2d A;
  A << 1.0, p.dt, 0.0, 1.0;
  return A;
}
inline Eigen::Vector2d DiB(const DoubleIntegratorParams& p) { return {0.5 * p.dt * p.dt, p.dt}; }

/// Discounted LQR by Riccati iteration to convergence:
///   P <- Q + g A^T P A - g^2 A^T P B (R + g B^T P B)^-1 B^T P A,
///   K  = g (R + g B^T P B)^-1 B^T P A,  u = -K x;  cost-to-go x^T P x (+ a noise constant).
struct LqrSolution {
  Eigen::Matrix2d P;
  Eigen::RowVector2d K;
  int iterations = 0;
};
inline LqrSolution SolveDiscountedLqr(const DoubleIntegratorParams& p, double gamma) {
  const Eigen::Matrix2d A = DiA(p);
  const Eigen::Vector2d B = DiB(p);
  LqrSolution s;
  s.P = p.Q;
  for (s.iterations = 1; s.iterations < 100000; ++s.iterations) {
    const double S = p.R + gamma * B.dot(s.P * B);
    const Eigen::RowVector2d BtPA = B.transpose() * s.P * A;
    const Eigen::Matrix2d next =
        p.Q + gamma * A.transpose() * s.P * A - gamma * gamma * BtPA.transpose() * BtPA / S;
    const double change = (next - s.P).cwiseAbs().maxCoeff();
    s.P = next;
    if (change < 1e-13) break;
  }
  const double S = p.R + gamma * B.dot(s.P * B);
  s.K = gamma * (B.transpose() * s.P * A) / S;
  return s;
}

class DoubleIntegratorEnv : public ppo::VecEnv {
 public:
  DoubleIntegratorEnv(int num_envs, const DoubleIntegratorParams& p) : p_(p) {
    spec_.num_envs = num_envs;
    spec_.obs_dim = 2;
    spec_.privileged_dim = 2;
    spec_.action_dim = 1;
    spec_.metric_names = {"final_abs_position"};
    x_.resize(num_envs);
    t_.resize(num_envs);
    rng_.resize(num_envs);
  }
  const ppo::VecEnvSpec& spec() const override { return spec_; }

  void Reset(std::uint64_t seed, ppo::VecEnvOutput* out) override {
    for (int e = 0; e < spec_.num_envs; ++e) {
      rng_[e].seed(seed * 1000003ULL + static_cast<std::uint64_t>(e));
      StartEpisode(e);
    }
    out->ClearStepResults();
    Write(out);
  }

  void Step(const nn::Matrix& actions, ppo::VecEnvOutput* out) override {
    const Eigen::Matrix2d A = DiA(p_);
    const Eigen::Vector2d B = DiB(p_);
    out->episodes.clear();
    for (int e = 0; e < spec_.num_envs; ++e) {
      const double u = actions(e, 0);
      const Eigen::Vector2d& x = x_[e];
      out->rewards[e] = static_cast<float>(-(x.dot(p_.Q * x) + p_.R * u * u));
      std::normal_distribution<double> noise(0.0, p_.noise_std);
      const double w0 = noise(rng_[e]);
      const double w1 = noise(rng_[e]);
      x_[e] = A * x + B * u + Eigen::Vector2d(w0, w1);
      t_[e] += 1;
      const bool time_out = t_[e] >= p_.episode_length;
      out->dones[e] = time_out ? 1 : 0;
      out->time_outs[e] = time_out ? 1 : 0;
      if (time_out) {
        out->episodes.push_back({e, {std::abs(x_[e][0])}});
        StartEpisode(e);
      }
    }
    Write(out);
  }

  void SaveState(std::string* bytes) const override {
    std::ostringstream s;
    s << std::hexfloat;
    for (int e = 0; e < spec_.num_envs; ++e) {
      s << x_[e][0] << ' ' << x_[e][1] << ' ' << t_[e] << ' ' << rng_[e] << ' ';
    }
    *bytes += s.str();
  }
  void LoadState(const std::string& bytes) override {
    std::istringstream s(bytes);
    for (int e = 0; e < spec_.num_envs; ++e) {
      std::string a, b;
      s >> a >> b >> t_[e] >> rng_[e];
      x_[e] = {std::strtod(a.c_str(), nullptr), std::strtod(b.c_str(), nullptr)};
    }
    if (!s) throw std::runtime_error("DoubleIntegratorEnv::LoadState: bad state");
  }

 private:
  void StartEpisode(int e) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double p0 = u(rng_[e]);
    const double v0 = u(rng_[e]);
    x_[e] = {p0, v0};
    t_[e] = 0;
  }
  void Write(ppo::VecEnvOutput* out) const {
    for (int e = 0; e < spec_.num_envs; ++e) {
      out->obs.row(e) = x_[e].cast<float>().transpose();
      out->privileged.row(e) = x_[e].cast<float>().transpose();
    }
  }

  DoubleIntegratorParams p_;
  ppo::VecEnvSpec spec_;
  std::vector<Eigen::Vector2d> x_;
  std::vector<int> t_;
  std::vector<std::mt19937_64> rng_;
};

/// A small actor-critic sized for the double integrator (2 observations, 1 action).
inline ppo::ActorCriticConfig SmallDoubleIntegratorPolicy() {
  ppo::ActorCriticConfig c;
  c.obs_dim = 2;
  c.privileged_dim = 2;
  c.action_dim = 1;
  c.latent_dim = 2;
  c.encoder_hidden = {8};
  c.actor_hidden = {16, 16};
  c.critic_hidden = {16, 16};
  return c;
}

/// An empty directory <tmp>/<suite>/<name> (removed first if it exists).
inline std::string FreshTempDir(const std::string& suite, const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / suite / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace springbok::testing
