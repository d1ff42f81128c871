// Check 4, a harder sanity task: pendulum swing-up with a torque limit (pendulum.h). PPO must
// improve the mean episode return well beyond a random policy's: at least halve the cost of
// uniformly random actions. The curve (mean return per iteration) is printed.
#include "tests/learning/pendulum.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "learning/ppo/runner.h"

namespace springbok::ppo {
namespace {

using testing::PendulumEnv;

constexpr double kRewardScale = 0.1;

// Mean undiscounted return (cost units of Gym's Pendulum) of `policy` over n episodes of 200 steps
// from fixed random starts. policy(obs (n x 3), privileged (n x 2), actions* (n x 1)).
template <typename Policy>
double MeanReturn(const Policy& policy, int n, std::uint64_t seed) {
  PendulumEnv env(n, kRewardScale);
  VecEnvOutput out;
  out.Resize(env.spec());
  env.Reset(seed, &out);
  nn::Matrix actions(n, 1);
  double total = 0.0;
  for (int t = 0; t < PendulumEnv::kEpisodeLength; ++t) {
    policy(out.obs, out.privileged, &actions);
    env.Step(actions, &out);
    total += out.rewards.cast<double>().sum();
  }
  return total / kRewardScale / n;
}

TEST(PendulumTest, PpoImprovesWellBeyondRandom) {
  const auto start = std::chrono::steady_clock::now();
  std::mt19937_64 rng(17);
  auto random_policy = [&](const nn::Matrix&, const nn::Matrix&, nn::Matrix* a) {
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (Eigen::Index i = 0; i < a->rows(); ++i) (*a)(i, 0) = u(rng);
  };
  const double random_return = MeanReturn(random_policy, 256, 1000);

  ActorCriticConfig ac;
  ac.obs_dim = 3;
  ac.privileged_dim = 2;
  ac.action_dim = 1;
  ac.latent_dim = 4;
  ac.encoder_hidden = {32};
  ac.actor_hidden = {64, 64};
  ac.critic_hidden = {64, 64};
  PpoConfig pc;
  pc.gamma = 0.95f;  // swing-up is a short-horizon task (rl-zoo uses 0.9 for Pendulum)
  pc.entropy_coef = 0.0f;
  RunnerConfig rc;
  rc.num_steps_per_env = PendulumEnv::kEpisodeLength;  // every iteration ends every episode
  rc.seed = 2;
  rc.print_progress = false;
  PendulumEnv env(32, kRewardScale);
  Runner runner(&env, ac, pc, rc);
  const int kIterations = 60;
  runner.Learn(kIterations);
  std::printf("pendulum: random policy %.1f\npendulum curve (iteration: mean return):",
              random_return);
  for (const IterationLog& log : runner.history()) {
    std::printf("%s%d: %.0f", log.iteration % 10 == 1 ? "\n  " : "  ", log.iteration,
                log.metrics[0]);
  }
  ActorCriticWorkspace ws;
  auto ppo_policy = [&](const nn::Matrix& obs, const nn::Matrix& priv, nn::Matrix* a) {
    *a = DeterministicAction(runner.policy(), obs, priv, &ws);
  };
  const double final_return = MeanReturn(ppo_policy, 256, 1000);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "\npendulum: deterministic policy after %d iterations (%lld samples): %.1f, "
      "first iteration %.1f, %.1f s\n",
      kIterations, static_cast<long long>(runner.history().back().total_steps), final_return,
      runner.history().front().metrics[0], seconds);
  EXPECT_GT(final_return, 0.5 * random_return);
}

}  // namespace
}  // namespace springbok::ppo
