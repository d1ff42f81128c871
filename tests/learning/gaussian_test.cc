#include "learning/nn/gaussian.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tests/learning/fd.h"

namespace springbok::nn {
namespace {

using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;
using testing::RandomMatrix;

double NormalLogPdf(double x, double mu, double sigma) {
  return -0.5 * (x - mu) * (x - mu) / (sigma * sigma) - std::log(sigma) -
         0.5 * std::log(2 * std::numbers::pi);
}

TEST(GaussianTest, LogProbIsSumOfNormalLogPdfs) {
  std::mt19937_64 rng(1);
  const Matrix mu = RandomMatrix(5, 3, &rng), a = RandomMatrix(5, 3, &rng, 2.0f);
  Vector log_std(3);
  log_std << -0.5f, 0.0f, 0.7f;
  Vector logp(5);
  GaussianLogProb(mu, log_std, a, logp);
  for (int b = 0; b < 5; ++b) {
    double want = 0;
    for (int i = 0; i < 3; ++i) want += NormalLogPdf(a(b, i), mu(b, i), std::exp(log_std[i]));
    EXPECT_NEAR(logp[b], want, 1e-5);
  }
}

TEST(GaussianTest, LogProbGradientsMatchFiniteDifferences) {
  std::mt19937_64 rng(2);
  const int B = 4, A = 3;
  const Matrix mu = RandomMatrix(B, A, &rng), a = RandomMatrix(B, A, &rng, 2.0f);
  Vector log_std(A);
  log_std << -0.3f, 0.1f, 0.4f;
  Vector w(B);
  w << 0.5f, -1.0f, 2.0f, 0.25f;  // L = sum_b w_b log p_b
  // Parameters of the check: [mu (row-major), log_std].
  Vector x(B * A + A);
  x << Eigen::Map<const Vector>(mu.data(), B * A), log_std;
  auto loss = [&](const Vector& p) {
    Vector logp(B);
    GaussianLogProb(ConstMatrixMap(p.data(), B, A), p.tail(A), a, logp);
    return w.cast<double>().dot(logp.cast<double>());
  };
  Matrix d_mu(B, A);
  Vector d_log_std = Vector::Zero(A);
  GaussianLogProbBackward(mu, log_std, a, w, d_mu, d_log_std);
  Vector analytic(B * A + A);
  analytic << Eigen::Map<const Vector>(d_mu.data(), B * A), d_log_std;
  ExpectGradientNear(analytic, FiniteDifferenceGradient(loss, x, 1e-3f), "log-prob");
}

TEST(GaussianTest, EntropyMatchesMonteCarloAndItsGradient) {
  Vector log_std(2);
  log_std << -0.4f, 0.6f;
  // H = -E[log p] estimated with 200k samples.
  std::mt19937_64 rng(3);
  const Matrix mu = Matrix::Zero(200000, 2);
  Matrix a(200000, 2);
  GaussianSample(mu, log_std, &rng, a);
  Vector logp(200000);
  GaussianLogProb(mu, log_std, a, logp);
  EXPECT_NEAR(GaussianEntropy(log_std), -logp.cast<double>().mean(), 5e-3);
  auto loss = [](const Vector& p) { return double{GaussianEntropy(p)}; };
  ExpectGradientNear(Vector::Ones(2), FiniteDifferenceGradient(loss, log_std, 1e-2f), "entropy");
  // Samples: mean mu, standard deviation sigma.
  EXPECT_NEAR(a.col(0).cast<double>().mean(), 0.0, 5e-3);
  EXPECT_NEAR(std::sqrt(a.col(1).cast<double>().squaredNorm() / 200000), std::exp(0.6), 5e-3);
}

TEST(GaussianTest, KlMatchesClosedFormInDoubleAndIsZeroForEqualHeads) {
  std::mt19937_64 rng(4);
  const Matrix mu_old = RandomMatrix(3, 2, &rng), mu_new = RandomMatrix(3, 2, &rng);
  Vector ls_old(2), ls_new(2);
  ls_old << 0.2f, -0.5f;
  ls_new << -0.1f, 0.3f;
  Vector kl(3);
  GaussianKl(mu_old, ls_old, mu_new, ls_new, kl);
  for (int b = 0; b < 3; ++b) {
    double want = 0;
    for (int i = 0; i < 2; ++i) {
      const double s0 = std::exp(double{ls_old[i]}), s1 = std::exp(double{ls_new[i]});
      const double d = double{mu_old(b, i)} - mu_new(b, i);
      want += std::log(s1 / s0) + (s0 * s0 + d * d) / (2 * s1 * s1) - 0.5;
    }
    EXPECT_NEAR(kl[b], want, 1e-5);
  }
  GaussianKl(mu_old, ls_old, mu_old, ls_old, kl);
  EXPECT_LT(kl.cwiseAbs().maxCoeff(), 1e-6);
}

}  // namespace
}  // namespace springbok::nn
