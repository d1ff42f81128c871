#include "learning/ppo/ppo.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "learning/nn/gaussian.h"
#include "tests/learning/fd.h"

namespace springbok::ppo {
namespace {

using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;

nn::Matrix RandomMatrix(int rows, int cols, std::mt19937_64* rng, float scale = 1.0f) {
  std::uniform_real_distribution<float> u(-scale, scale);
  nn::Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(*rng);
  return m;
}

ActorCriticConfig SmallConfig() {
  ActorCriticConfig c;
  c.obs_dim = 3;
  c.privileged_dim = 2;
  c.action_dim = 2;
  c.latent_dim = 2;
  c.encoder_hidden = {8};
  c.actor_hidden = {8};
  c.critic_hidden = {8};
  return c;
}

// A minibatch collected by a policy pi_old, evaluated at a perturbed pi: ratios spread well past
// the clip range. Samples within 0.03 of a kink of the loss (ratio = 1 +- eps, |V - V_old| = eps)
// get a zero advantage / a value target far from the kink, so central differences with
// h = 1e-3 never cross a kink.
struct LossFixture {
  PpoConfig config;
  ActorCritic old_ac, ac;
  PpoBatch batch;
  int flat_surrogate = 0, active_surrogate = 0, clipped_value = 0;

  explicit LossFixture(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    old_ac = MakeActorCritic(SmallConfig(), seed);
    ac = old_ac;
    std::normal_distribution<float> n(0.0f, 1.0f);
    for (Eigen::Index i = 0; i < ac.theta.size(); ++i) ac.theta[i] += 0.15f * n(rng);
    const int B = 32;
    batch.obs = RandomMatrix(B, 3, &rng);
    batch.privileged = RandomMatrix(B, 2, &rng);
    ActorCriticWorkspace ws;
    batch.old_mu = ActorForward(old_ac, batch.obs, batch.privileged, &ws);
    batch.old_log_std = old_ac.log_std();
    batch.actions.resize(B, 2);
    nn::GaussianSample(batch.old_mu, batch.old_log_std, &rng, batch.actions);
    batch.old_log_probs.resize(B);
    nn::GaussianLogProb(batch.old_mu, batch.old_log_std, batch.actions, batch.old_log_probs);
    nn::Vector logp(B);
    nn::GaussianLogProb(ActorForward(ac, batch.obs, batch.privileged, &ws), ac.log_std(),
                        batch.actions, logp);
    const nn::Matrix V = CriticForward(ac, batch.obs, batch.privileged, &ws);
    batch.advantages = RandomMatrix(B, 1, &rng, 2.0f).col(0);
    batch.returns = RandomMatrix(B, 1, &rng, 2.0f).col(0);
    batch.old_values.resize(B);
    const float eps = config.clip_param;
    for (int b = 0; b < B; ++b) {
      const float ratio = std::exp(logp[b] - batch.old_log_probs[b]);
      if (std::abs(ratio - (1 - eps)) < 0.03f || std::abs(ratio - (1 + eps)) < 0.03f) {
        batch.advantages[b] = 0.0f;
      }
      const float a = batch.advantages[b];
      if ((ratio > 1 + eps && a > 0) || (ratio < 1 - eps && a < 0)) ++flat_surrogate;
      if (ratio > 1 - eps && ratio < 1 + eps && a != 0) ++active_surrogate;
      // V_old at 0.1 (inside the clip) or 0.5 (outside) from V, alternately.
      batch.old_values[b] = V(b, 0) + (b % 2 == 0 ? 0.1f : -0.5f);
      // Value target on the far side, so that the clipped term can win.
      batch.returns[b] = V(b, 0) + (b % 4 < 2 ? 1.0f : -1.0f);
      const float vc = batch.old_values[b] + std::clamp(V(b, 0) - batch.old_values[b], -eps, eps);
      const float l1 = (V(b, 0) - batch.returns[b]) * (V(b, 0) - batch.returns[b]);
      if ((vc - batch.returns[b]) * (vc - batch.returns[b]) > l1 + 0.05f) ++clipped_value;
    }
  }
};

TEST(PpoLossTest, TermsMatchDefinitionsInDouble) {
  LossFixture f(1);
  PpoWorkspace ws;
  const PpoLossTerms terms = PpoLoss(f.config, f.ac, f.batch, &ws);
  ActorCriticWorkspace acw;
  const nn::Matrix mu = ActorForward(f.ac, f.batch.obs, f.batch.privileged, &acw);
  const nn::Matrix V = CriticForward(f.ac, f.batch.obs, f.batch.privileged, &acw);
  const int B = 32;
  const double eps = f.config.clip_param;
  double surrogate = 0, value = 0, kl = 0;
  for (int b = 0; b < B; ++b) {
    double logp = 0, klb = 0;
    for (int i = 0; i < 2; ++i) {
      const double s = std::exp(double{f.ac.log_std()[i]});
      const double s0 = std::exp(double{f.batch.old_log_std[i]});
      const double d = double{f.batch.actions(b, i)} - mu(b, i);
      logp += -0.5 * d * d / (s * s) - std::log(s) - 0.5 * std::log(2 * M_PI);
      const double dm = double{f.batch.old_mu(b, i)} - mu(b, i);
      klb += std::log(s / s0) + (s0 * s0 + dm * dm) / (2 * s * s) - 0.5;
    }
    const double ratio = std::exp(logp - f.batch.old_log_probs[b]);
    const double A = f.batch.advantages[b];
    surrogate += std::max(-A * ratio, -A * std::clamp(ratio, 1 - eps, 1 + eps)) / B;
    const double v = V(b, 0), v0 = f.batch.old_values[b], R = f.batch.returns[b];
    const double vc = v0 + std::clamp(v - v0, -eps, eps);
    value += std::max((v - R) * (v - R), (vc - R) * (vc - R)) / B;
    kl += klb / B;
  }
  EXPECT_NEAR(terms.surrogate, surrogate, 1e-5);
  EXPECT_NEAR(terms.value, value, 1e-5);
  EXPECT_NEAR(terms.kl, kl, 1e-5);
  const double entropy = 2 * (0.5 + 0.5 * std::log(2 * M_PI)) + f.ac.log_std().sum();
  EXPECT_NEAR(terms.entropy, entropy, 1e-5);
  EXPECT_NEAR(terms.total, surrogate + 1.0 * value - 0.01 * entropy, 1e-5);
}

TEST(PpoLossTest, GradientMatchesFiniteDifferences) {
  for (std::uint64_t seed : {1, 2}) {
    LossFixture f(seed);
    // Every branch of the loss is exercised.
    EXPECT_GT(f.flat_surrogate, 0);
    EXPECT_GT(f.active_surrogate, 0);
    EXPECT_GT(f.clipped_value, 0);
    PpoWorkspace ws;
    ActorCritic ac = f.ac;
    auto loss = [&](const nn::Vector& theta) {
      ac.theta = theta;
      return PpoLoss(f.config, ac, f.batch, &ws).total;
    };
    const Eigen::VectorXd fd = FiniteDifferenceGradient(loss, f.ac.theta, 1e-3f);
    PpoLoss(f.config, f.ac, f.batch, &ws);
    ExpectGradientNear(ws.grad, fd, "PPO loss, seed " + std::to_string(seed));
  }
}

TEST(PpoTest, AdaptiveLearningRateRule) {
  PpoConfig c;
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 0.03, 1e-3f), 1e-3f / 1.5f);  // kl > 2 target
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 0.004, 1e-3f), 1.5e-3f);      // kl < target / 2
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 0.01, 1e-3f), 1e-3f);         // in the band
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 0.0, 1e-3f), 1e-3f);          // kl = 0: unchanged
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 1.0, 1.2e-5f), 1e-5f);        // floor
  EXPECT_FLOAT_EQ(AdaptLearningRate(c, 1e-4, 8e-3f), 1e-2f);         // ceiling
}

TEST(PpoTest, DefaultsAreTheIssues) {
  const PpoConfig c;
  EXPECT_FLOAT_EQ(c.gamma, 0.99f);
  EXPECT_FLOAT_EQ(c.lambda, 0.95f);
  EXPECT_FLOAT_EQ(c.clip_param, 0.2f);
  EXPECT_FLOAT_EQ(c.value_loss_coef, 1.0f);
  EXPECT_FLOAT_EQ(c.entropy_coef, 0.01f);
  EXPECT_EQ(c.num_learning_epochs, 5);
  EXPECT_EQ(c.num_mini_batches, 4);
  EXPECT_FLOAT_EQ(c.desired_kl, 0.01f);
  EXPECT_FLOAT_EQ(c.lr_factor, 1.5f);
  EXPECT_FLOAT_EQ(c.min_lr, 1e-5f);
  EXPECT_FLOAT_EQ(c.max_lr, 1e-2f);
  EXPECT_FLOAT_EQ(c.max_grad_norm, 1.0f);
  PpoConfig bad;
  bad.num_mini_batches = 0;
  try {
    bad.Validate();
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ppo.num_mini_batches"), std::string::npos);
  }
}

RolloutStorage RandomStorage(int T, int N, const ActorCritic& ac, std::mt19937_64* rng) {
  RolloutStorage s;
  s.Resize(T, N, ac.config.obs_dim, ac.config.privileged_dim, ac.config.action_dim);
  s.obs = RandomMatrix(T * N, ac.config.obs_dim, rng);
  s.privileged = RandomMatrix(T * N, ac.config.privileged_dim, rng);
  ActorCriticWorkspace ws;
  s.mu = ActorForward(ac, s.obs, s.privileged, &ws);
  s.log_std = ac.log_std();
  nn::GaussianSample(s.mu, s.log_std, rng, s.actions);
  nn::GaussianLogProb(s.mu, s.log_std, s.actions, s.log_probs);
  s.values = CriticForward(ac, s.obs, s.privileged, &ws).col(0);
  s.rewards = RandomMatrix(T * N, 1, rng).col(0);
  nn::Vector last = RandomMatrix(N, 1, rng).col(0);
  ComputeReturns(0.99f, 0.95f, last, &s);
  NormalizeAdvantages(&s);
  return s;
}

TEST(PpoTest, UpdateIsBitwiseIdenticalForOneAndTwoThreads) {
  ActorCriticConfig c = SmallConfig();
  c.actor_hidden = {64, 32};
  c.critic_hidden = {64, 32};
  std::mt19937_64 rng(7);
  const ActorCritic ac0 = MakeActorCritic(c, 7);
  const RolloutStorage storage = RandomStorage(16, 256, ac0, &rng);  // minibatches of 1024 rows
  const PpoConfig pc;
  auto run = [&](int threads) {
    ActorCritic ac = ac0;
    nn::AdamState adam;
    adam.Reset(ac.num_params);
    float lr = pc.learning_rate;
    std::mt19937_64 r(11);
    PpoWorkspace ws;
    tbb::task_arena arena(threads);
    arena.execute([&] { PpoUpdate(pc, storage, &ac, &adam, &lr, &r, &ws); });
    return std::make_pair(ac.theta, lr);
  };
  const auto [theta1, lr1] = run(1);
  const auto [theta2, lr2] = run(2);
  EXPECT_EQ(theta1, theta2);
  EXPECT_EQ(lr1, lr2);
  EXPECT_NE(theta1, ac0.theta);
}

// With zero advantages the surrogate gives log_std no gradient and the entropy bonus alone grows
// every sigma; max_action_std caps them (the FTG frequency actions' failure in training).
TEST(PpoTest, MaxActionStdCapsSigmaAgainstTheEntropyBonus) {
  std::mt19937_64 rng(3);
  const ActorCritic ac0 = MakeActorCritic(SmallConfig(), 3);
  RolloutStorage storage = RandomStorage(8, 64, ac0, &rng);
  storage.advantages.setZero();
  auto run = [&](float cap) {
    PpoConfig pc;
    pc.entropy_coef = 1.0f;
    pc.adaptive_lr = false;
    pc.learning_rate = 0.05f;
    pc.max_action_std = cap;
    ActorCritic ac = ac0;
    nn::AdamState adam;
    adam.Reset(ac.num_params);
    float lr = pc.learning_rate;
    std::mt19937_64 r(5);
    PpoWorkspace ws;
    for (int k = 0; k < 3; ++k) PpoUpdate(pc, storage, &ac, &adam, &lr, &r, &ws);
    return nn::Vector(ac.log_std().array().exp());
  };
  const nn::Vector free = run(0.0f), capped = run(1.2f);
  EXPECT_GT(free.minCoeff(), 1.5f) << "the entropy bonus grows sigma from 1";
  EXPECT_LE(capped.maxCoeff(), 1.2f + 1e-6f);
  EXPECT_GE(capped.minCoeff(), 1.2f - 1e-6f);
}

}  // namespace
}  // namespace springbok::ppo
