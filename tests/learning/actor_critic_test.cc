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

// Widening 4 -> 7 privileged features: whatever the new features hold, actions and values are the
// narrow policy's on the first four, and the new features' encoder weights get a gradient (they
// can learn).
TEST(ActorCriticTest, WidenPrivilegedKeepsTheOutputsAndLearnsTheNewFeatures) {
  std::mt19937_64 rng(6);
  ActorCritic narrow = MakeActorCritic(SmallConfig(), 7);
  const int B = 20;
  const nn::Matrix obs = RandomMatrix(B, 3, &rng), priv = RandomMatrix(B, 7, &rng);
  narrow.obs_normalizer.Update(2.0f * obs);
  narrow.privileged_normalizer.Update(3.0f * priv.leftCols(4).array() - 1.0f);
  const ActorCritic wide = WidenPrivileged(narrow, 7);
  ASSERT_EQ(wide.config.privileged_dim, 7);
  EXPECT_EQ(wide.encoder.widths.front(), 7);
  EXPECT_EQ(wide.critic.widths.front(), 3 + 7);
  EXPECT_EQ(wide.privileged_normalizer.count, narrow.privileged_normalizer.count);
  EXPECT_EQ(wide.privileged_normalizer.mean.tail(3), Eigen::VectorXd::Zero(3));
  EXPECT_EQ(wide.privileged_normalizer.var.tail(3), Eigen::VectorXd::Ones(3));
  EXPECT_EQ(wide.log_std(), narrow.log_std());

  ActorCriticWorkspace ws_n, ws_w;
  const nn::Matrix mu_n = DeterministicAction(narrow, obs, priv.leftCols(4), &ws_n);
  const nn::Matrix mu_w = DeterministicAction(wide, obs, priv, &ws_w);
  EXPECT_LT((mu_w - mu_n).cwiseAbs().maxCoeff(), 1e-6f);
  const nn::Matrix v_n = CriticForward(narrow, obs, priv.leftCols(4), &ws_n);
  const nn::Matrix v_w = CriticForward(wide, obs, priv, &ws_w);
  EXPECT_LT((v_w - v_n).cwiseAbs().maxCoeff(), 1e-6f);

  // Gradient of sum(mu) + sum(V) on the new rows of the encoder's and critic's first layers.
  ActorForward(wide, obs, priv, &ws_w);
  CriticForward(wide, obs, priv, &ws_w);
  nn::Vector grad = nn::Vector::Zero(wide.num_params);
  const nn::Matrix ones_mu = nn::Matrix::Ones(B, 2), ones_v = nn::Matrix::Ones(B, 1);
  ActorCriticBackward(wide, priv, ones_mu, ones_v, &ws_w, &grad);
  const nn::ConstMatrixMap dW_enc(grad.data() + wide.encoder_offset, 7, 6);
  const nn::ConstMatrixMap dW_critic(grad.data() + wide.critic_offset, 10, 6);
  EXPECT_GT(dW_enc.bottomRows(3).cwiseAbs().maxCoeff(), 1e-4f);
  EXPECT_GT(dW_critic.bottomRows(3).cwiseAbs().maxCoeff(), 1e-4f);

  EXPECT_THROW(WidenPrivileged(narrow, 3), std::invalid_argument);
}

TEST(ActorCriticTest, WidenLatentKeepsTheOutputsAndLearnsTheNewChannels) {
  std::mt19937_64 rng(8);
  ActorCritic narrow = MakeActorCritic(SmallConfig(), 9);
  const int B = 20;
  const nn::Matrix obs = RandomMatrix(B, 3, &rng), priv = RandomMatrix(B, 4, &rng);
  narrow.obs_normalizer.Update(2.0f * obs);
  narrow.privileged_normalizer.Update(3.0f * priv.array() - 1.0f);
  const ActorCritic wide = WidenLatent(narrow, 5);
  ASSERT_EQ(wide.config.latent_dim, 5);
  EXPECT_EQ(wide.encoder.widths, (std::vector<int>{4, 6, 5}));
  EXPECT_EQ(wide.actor.widths, (std::vector<int>{3 + 5, 7, 5, 2}));
  EXPECT_EQ(wide.critic.widths, narrow.critic.widths);
  EXPECT_EQ(wide.privileged_normalizer.mean, narrow.privileged_normalizer.mean);
  EXPECT_EQ(wide.log_std(), narrow.log_std());

  ActorCriticWorkspace ws_n, ws_w;
  const nn::Matrix mu_n = DeterministicAction(narrow, obs, priv, &ws_n);
  const nn::Matrix mu_w = DeterministicAction(wide, obs, priv, &ws_w);
  EXPECT_LT((mu_w - mu_n).cwiseAbs().maxCoeff(), 1e-6f);
  const nn::Matrix v_n = CriticForward(narrow, obs, priv, &ws_n);
  const nn::Matrix v_w = CriticForward(wide, obs, priv, &ws_w);
  EXPECT_LT((v_w - v_n).cwiseAbs().maxCoeff(), 1e-6f);
  // The new latent channels are not constant: the encoder's new outputs carry the input.
  const nn::Matrix latent = nn::MlpForward(wide.encoder, wide.encoder_theta(), priv, &ws_w.encoder);
  EXPECT_GT(
      (latent.rightCols(3).rowwise() - latent.rightCols(3).colwise().mean()).cwiseAbs().maxCoeff(),
      1e-3f);

  // Gradient of sum(mu) on the actor's first-layer rows that read the new channels: non-zero.
  ActorForward(wide, obs, priv, &ws_w);
  CriticForward(wide, obs, priv, &ws_w);
  nn::Vector grad = nn::Vector::Zero(wide.num_params);
  const nn::Matrix ones_mu = nn::Matrix::Ones(B, 2), ones_v = nn::Matrix::Ones(B, 1);
  ActorCriticBackward(wide, priv, ones_mu, ones_v, &ws_w, &grad);
  const nn::ConstMatrixMap dW_actor(grad.data() + wide.actor_offset, 3 + 5, 7);
  EXPECT_GT(dW_actor.bottomRows(3).cwiseAbs().maxCoeff(), 1e-4f);

  EXPECT_THROW(WidenLatent(narrow, 1), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::ppo
