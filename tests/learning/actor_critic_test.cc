#include "learning/ppo/actor_critic.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/learning/fd.h"

namespace springbok::ppo {
namespace {

using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;

nn::Matrix RandomMatrix(int rows, int cols, std::mt19937_64* rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  nn::Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(*rng);
  return m;
}

double Dot(const nn::Matrix& a, const nn::Matrix& b) {
  return (a.cast<double>().array() * b.cast<double>().array()).sum();
}

ActorCriticConfig SmallConfig() {
  ActorCriticConfig c;
  c.obs_dim = 3;
  c.privileged_dim = 4;
  c.action_dim = 2;
  c.latent_dim = 2;
  c.encoder_hidden = {6};
  c.actor_hidden = {7, 5};
  c.critic_hidden = {6};
  return c;
}

TEST(ActorCriticTest, DefaultLayoutIsTheTeachers) {
  const ActorCritic ac = MakeActorCritic(ActorCriticConfig{}, 1);
  EXPECT_EQ(ac.encoder.widths, (std::vector<int>{46, 256, 128, 16}));
  EXPECT_EQ(ac.actor.widths, (std::vector<int>{133 + 16, 256, 128, 64, 16}));
  EXPECT_EQ(ac.critic.widths, (std::vector<int>{133 + 46, 256, 128, 64, 1}));
  EXPECT_EQ(ac.num_params,
            ac.encoder.NumParams() + ac.actor.NumParams() + ac.critic.NumParams() + 16);
  EXPECT_EQ(ac.log_std(), nn::Vector::Zero(16));  // init_noise_std 1
}

// L = sum(C_mu .* mu) + sum(c_v .* V): the encoder gets its gradient only through the actor.
TEST(ActorCriticTest, BackwardMatchesFiniteDifferencesThroughTheEncoder) {
  std::mt19937_64 rng(2);
  const ActorCritic ac0 = MakeActorCritic(SmallConfig(), 3);
  const int B = 5;
  const nn::Matrix obs = RandomMatrix(B, 3, &rng), priv = RandomMatrix(B, 4, &rng);
  const nn::Matrix c_mu = RandomMatrix(B, 2, &rng), c_v = RandomMatrix(B, 1, &rng);
  ActorCritic ac = ac0;
  ActorCriticWorkspace ws;
  auto loss = [&](const nn::Vector& theta) {
    ac.theta = theta;
    const double a = Dot(c_mu, ActorForward(ac, obs, priv, &ws));
    return a + Dot(c_v, CriticForward(ac, obs, priv, &ws));
  };
  const Eigen::VectorXd fd = FiniteDifferenceGradient(loss, ac0.theta);
  ac.theta = ac0.theta;
  ActorForward(ac, obs, priv, &ws);
  CriticForward(ac, obs, priv, &ws);
  nn::Vector grad = nn::Vector::Zero(ac.num_params);
  ActorCriticBackward(ac, priv, c_mu, c_v, &ws, &grad);
  ExpectGradientNear(grad, fd, "actor-critic");
  EXPECT_GT(grad.segment(ac.encoder_offset, ac.encoder.NumParams()).norm(), 1e-2);
}

TEST(ActorCriticTest, DeterministicActionAppliesTheNormalisers) {
  std::mt19937_64 rng(4);
  ActorCritic ac = MakeActorCritic(SmallConfig(), 5);
  const nn::Matrix obs = RandomMatrix(50, 3, &rng), priv = RandomMatrix(50, 4, &rng);
  ac.obs_normalizer.Update(3.0f * obs);
  ac.privileged_normalizer.Update(priv.array() + 1.0f);
  nn::Matrix obs_n(50, 3), priv_n(50, 4);
  ac.obs_normalizer.Apply(obs, obs_n);
  ac.privileged_normalizer.Apply(priv, priv_n);
  ActorCriticWorkspace ws1, ws2;
  const nn::Matrix want = ActorForward(ac, obs_n, priv_n, &ws1);
  EXPECT_EQ(DeterministicAction(ac, obs, priv, &ws2), want);
}

TEST(ActorCriticTest, ValidateNamesKeyAndValue) {
  ActorCriticConfig c = SmallConfig();
  c.actor_hidden = {7, -1};
  try {
    MakeActorCritic(c, 1);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actor_critic.actor_hidden[1]"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("-1"), std::string::npos) << e.what();
  }
  c = SmallConfig();
  c.latent_dim = 0;
  EXPECT_THROW(MakeActorCritic(c, 1), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::ppo
