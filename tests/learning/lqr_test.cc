// Check 3, the known-answer learning test: PPO on the noisy double integrator (double_integrator.h)
// must learn a policy whose discounted return is within 5% of the optimal LQR policy's, computed
// here by Riccati iteration, within a training budget that runs in well under two minutes.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "learning/ppo/runner.h"
#include "tests/learning/double_integrator.h"

namespace springbok::ppo {
namespace {

using testing::DoubleIntegratorParams;
using testing::LqrSolution;

constexpr double kGamma = 0.99;
// Episodes of 40 steps (the closed-loop transient lasts ~30): most samples carry signal; time-outs
// are bootstrapped, so the objective stays the infinite-horizon discounted one. 128 envs x 40
// steps = 5120 samples per iteration; 150 iterations take ~15 s on one core.
constexpr int kEpisodeLength = 40, kEnvs = 128, kSteps = 40, kIterations = 150;

// M initial states x_0 ~ U([-1,1]^2), fixed.
Eigen::MatrixXd InitialStates(int M) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd X(M, 2);
  for (int i = 0; i < M; ++i) X.row(i) << u(rng), u(rng);
  return X;
}

// Mean discounted return sum_t gamma^t r_t over `horizon` steps from the initial states X0, with
// the same process noise for every policy (common random numbers).
// policy(X, U): X (M x 2) states -> U (M x 1) actions.
template <typename Policy>
double DiscountedReturn(const DoubleIntegratorParams& p, const Policy& policy,
                        const Eigen::MatrixXd& X0, int horizon) {
  const Eigen::Matrix2d A = testing::DiA(p);
  const Eigen::Vector2d B = testing::DiB(p);
  std::mt19937_64 rng(54321);
  std::normal_distribution<double> noise(0.0, p.noise_std);
  const int M = static_cast<int>(X0.rows());
  Eigen::MatrixXd X = X0;
  nn::Matrix Xf(M, 2), U(M, 1);
  double total = 0.0, discount = 1.0;
  for (int t = 0; t < horizon; ++t) {
    Xf = X.cast<float>();
    policy(Xf, &U);
    for (int i = 0; i < M; ++i) {
      const Eigen::Vector2d x = X.row(i).transpose();
      const double a = U(i, 0);
      total += discount * -(x.dot(p.Q * x) + p.R * a * a);
      const Eigen::Vector2d next = A * x + B * a;
      X(i, 0) = next[0] + noise(rng);
      X(i, 1) = next[1] + noise(rng);
    }
    discount *= kGamma;
  }
  return total / M;
}

TEST(LqrTest, PpoReachesTheOptimalDiscountedReturnWithinFivePercent) {
  const auto start = std::chrono::steady_clock::now();
  DoubleIntegratorParams p;
  p.episode_length = kEpisodeLength;
  const LqrSolution lqr = testing::SolveDiscountedLqr(p, kGamma);
  // Riccati fixed point: P = Q + g A'PA - g^2 A'PB (R + g B'PB)^-1 B'PA.
  const Eigen::Matrix2d A = testing::DiA(p);
  const Eigen::Vector2d B = testing::DiB(p);
  const double S = p.R + kGamma * B.dot(lqr.P * B);
  const Eigen::RowVector2d BtPA = B.transpose() * lqr.P * A;
  const Eigen::Matrix2d residual = p.Q + kGamma * A.transpose() * lqr.P * A -
                                   kGamma * kGamma * BtPA.transpose() * BtPA / S - lqr.P;
  ASSERT_LT(residual.cwiseAbs().maxCoeff(), 1e-9);

  const int M = 2000, horizon = 1000;  // gamma^1000 = 4e-5
  auto lqr_policy = [&](const nn::Matrix& X, nn::Matrix* U) {
    *U = -(X * lqr.K.cast<float>().transpose());
  };
  auto zero_policy = [](const nn::Matrix&, nn::Matrix* U) { U->setZero(); };
  const Eigen::MatrixXd X0 = InitialStates(M);
  const double j_lqr = DiscountedReturn(p, lqr_policy, X0, horizon);
  const double j_zero = DiscountedReturn(p, zero_policy, X0, horizon);
  // Cross-check of the evaluator against the LQR value function on the same initial states:
  // E[return | x0] = -(x0' P x0 + g / (1 - g) tr(P Sigma_w)); the process noise averages out to
  // well within 1%.
  const double j_analytic = -((X0 * lqr.P).cwiseProduct(X0).rowwise().sum().mean() +
                              kGamma / (1.0 - kGamma) * p.noise_std * p.noise_std * lqr.P.trace());
  EXPECT_NEAR(j_lqr, j_analytic, 0.01 * std::abs(j_analytic));
  std::printf("LQR: K = [%.4f %.4f], optimal return %.4f (analytic %.4f), zero policy %.4f\n",
              lqr.K[0], lqr.K[1], j_lqr, j_analytic, j_zero);

  ActorCriticConfig ac;
  ac.obs_dim = 2;
  ac.privileged_dim = 2;
  ac.action_dim = 1;
  ac.latent_dim = 2;
  ac.encoder_hidden = {16};
  ac.actor_hidden = {32, 32};
  ac.critic_hidden = {64, 64};
  // The state is O(1) already. A running normaliser would keep rescaling the inputs as the state
  // distribution contracts towards 0, which moves the learned policy (measured: ratio 1.003 at
  // iteration 50 drifting to 1.05 - 1.07 by 150 - 200 with it, 1.004 - 1.012 without).
  ac.normalize_observations = false;
  PpoConfig pc;  // the defaults of the issue
  RunnerConfig rc;
  rc.num_steps_per_env = kSteps;
  rc.seed = 3;
  rc.print_progress = false;
  testing::DoubleIntegratorEnv env(kEnvs, p);
  Runner runner(&env, ac, pc, rc);
  ActorCriticWorkspace ws;
  auto ppo_policy = [&](const nn::Matrix& X, nn::Matrix* U) {
    *U = DeterministicAction(runner.policy(), X, X, &ws);
  };
  const int kReport = 25;
  double j_ppo = 0.0;
  for (int it = 0; it < kIterations; it += kReport) {
    runner.Learn(kReport);
    j_ppo = DiscountedReturn(p, ppo_policy, X0, horizon);
    std::printf("LQR: iteration %3d  PPO return %.4f  ratio to optimal %.4f  lr %.2e\n",
                runner.iteration(), j_ppo, j_ppo / j_lqr, runner.learning_rate());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("LQR: %d iterations, %lld samples, %.1f s\n", runner.iteration(),
              static_cast<long long>(runner.history().back().total_steps), seconds);
  // Returns are negative: within 5% means J_ppo >= 1.05 J_lqr. The zero policy is far outside.
  EXPECT_GE(j_ppo, 1.05 * j_lqr);
  EXPECT_LT(j_zero, 1.5 * j_lqr);
  EXPECT_LT(seconds, 120.0);
}

}  // namespace
}  // namespace springbok::ppo
