// GP regression checked against a dense direct computation, finite differences and functions drawn
// from a GP with known length-scales.
#include "design/gp.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace springbok::design {
namespace {

constexpr int kSeeds = 20;

// Matern-5/2 written out directly from its definition, independent of gp.cc.
double DenseKernel(const Eigen::VectorXd& ell, double sf2, const Eigen::VectorXd& a,
                   const Eigen::VectorXd& b) {
  const double r = ((a - b).array() / ell.array()).matrix().norm();
  return sf2 * (1.0 + std::sqrt(5.0) * r + 5.0 * r * r / 3.0) * std::exp(-std::sqrt(5.0) * r);
}

struct Problem {
  Eigen::MatrixXd x;  // d x n
  Eigen::VectorXd z;
  Eigen::VectorXd known;
  Eigen::VectorXd theta;
};

Problem RandomProblem(int d, int n, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Problem p;
  p.x = Eigen::MatrixXd::NullaryExpr(d, n, [&] { return unit(*rng); });
  p.z = Eigen::VectorXd::NullaryExpr(n, [&] { return 2.0 * unit(*rng) - 1.0; });
  p.known = Eigen::VectorXd::NullaryExpr(n, [&] { return 0.05 * unit(*rng); });
  p.theta.resize(d + 2);
  for (int j = 0; j < d; ++j) p.theta[j] = std::log(0.1 + unit(*rng));
  p.theta[d] = std::log(0.5 + unit(*rng));
  p.theta[d + 1] = std::log(1e-3 + 0.1 * unit(*rng));
  return p;
}

Eigen::MatrixXd DenseK(const Problem& p) {
  const int d = static_cast<int>(p.x.rows()), n = static_cast<int>(p.x.cols());
  const Eigen::VectorXd ell = p.theta.head(d).array().exp();
  Eigen::MatrixXd k(n, n);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b)
      k(a, b) = DenseKernel(ell, std::exp(p.theta[d]), p.x.col(a), p.x.col(b));
    k(a, a) += std::exp(p.theta[d + 1]) + p.known[a];
  }
  return k;
}

TEST(GpTest, PosteriorEqualsDenseComputation) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(seed);
    const int d = 1 + seed % 4, n = 5 + seed % 7;
    const Problem p = RandomProblem(d, n, &rng);
    const GpModel m = ConditionGp(p.x, p.z, p.known, OutputTransform{}, p.theta);
    const Eigen::MatrixXd k_inv = DenseK(p).inverse();
    const Eigen::VectorXd ell = p.theta.head(d).array().exp();
    const double sf2 = std::exp(p.theta[d]);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    Eigen::MatrixXd u = Eigen::MatrixXd::NullaryExpr(d, 8, [&] { return unit(rng); });
    u.col(0) = p.x.col(0);  // at a data point too
    Eigen::VectorXd many_mean, many_var;
    PredictMany(m, u, &many_mean, &many_var);
    GpWorkspace work;
    for (int c = 0; c < u.cols(); ++c) {
      Eigen::VectorXd ks(n);
      for (int i = 0; i < n; ++i) ks[i] = DenseKernel(ell, sf2, u.col(c), p.x.col(i));
      const double mean = ks.dot(k_inv * p.z);
      const double var = sf2 - ks.dot(k_inv * ks);
      GpPrediction pred;
      Predict(m, u.col(c), true, &pred, &work);
      EXPECT_NEAR(pred.mean, mean, 1e-9) << "seed " << seed;
      EXPECT_NEAR(pred.variance, var, 1e-9) << "seed " << seed;
      EXPECT_NEAR(many_mean[c], mean, 1e-9) << "seed " << seed;
      EXPECT_NEAR(many_var[c], var, 1e-9) << "seed " << seed;
    }
  }
}

TEST(GpTest, LogMarginalLikelihoodEqualsDenseFormula) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(100 + seed);
    const Problem p = RandomProblem(1 + seed % 5, 4 + seed % 9, &rng);
    const Eigen::MatrixXd k = DenseK(p);
    const double dense = -0.5 * p.z.dot(k.inverse() * p.z) - 0.5 * std::log(k.determinant()) -
                         0.5 * p.z.size() * std::log(2.0 * std::numbers::pi);
    EXPECT_NEAR(LogMarginalLikelihood(p.x, p.z, p.known, p.theta, nullptr), dense, 1e-9)
        << "seed " << seed;
  }
}

TEST(GpTest, LogMarginalLikelihoodGradientMatchesFiniteDifferences) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(200 + seed);
    const Problem p = RandomProblem(1 + seed % 6, 6 + seed % 10, &rng);
    // With and without known noise.
    const Eigen::VectorXd known = seed % 2 ? p.known : Eigen::VectorXd();
    Eigen::VectorXd grad;
    LogMarginalLikelihood(p.x, p.z, known, p.theta, &grad);
    for (int k = 0; k < p.theta.size(); ++k) {
      const double h = 1e-5;
      Eigen::VectorXd tp = p.theta, tm = p.theta;
      tp[k] += h, tm[k] -= h;
      const double fd = (LogMarginalLikelihood(p.x, p.z, known, tp, nullptr) -
                         LogMarginalLikelihood(p.x, p.z, known, tm, nullptr)) /
                        (2.0 * h);
      EXPECT_NEAR(grad[k], fd, 1e-6 * (1.0 + std::abs(fd))) << "seed " << seed << " theta " << k;
    }
  }
}

TEST(GpTest, LogPriorGradientMatchesFiniteDifferences) {
  const GpOptions options;
  std::mt19937_64 rng(7);
  const Problem p = RandomProblem(3, 5, &rng);
  Eigen::VectorXd grad;
  LogPrior(options, p.theta, &grad);
  for (int k = 0; k < p.theta.size(); ++k) {
    Eigen::VectorXd tp = p.theta, tm = p.theta;
    tp[k] += 1e-6, tm[k] -= 1e-6;
    EXPECT_NEAR(grad[k], (LogPrior(options, tp, nullptr) - LogPrior(options, tm, nullptr)) / 2e-6,
                1e-6);
  }
}

TEST(GpTest, PredictionGradientsMatchFiniteDifferences) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(300 + seed);
    const int d = 1 + seed % 6;
    const Problem p = RandomProblem(d, 8 + seed % 5, &rng);
    const GpModel m = ConditionGp(p.x, p.z, p.known, OutputTransform{}, p.theta);
    std::uniform_real_distribution<double> unit(0.1, 0.9);
    const Eigen::VectorXd u = Eigen::VectorXd::NullaryExpr(d, [&] { return unit(rng); });
    GpWorkspace work;
    GpPrediction pred, plus, minus;
    Predict(m, u, true, &pred, &work);
    for (int j = 0; j < d; ++j) {
      Eigen::VectorXd up = u, um = u;
      const double h = 1e-6;
      up[j] += h, um[j] -= h;
      Predict(m, up, false, &plus, &work);
      Predict(m, um, false, &minus, &work);
      EXPECT_NEAR(pred.d_mean[j], (plus.mean - minus.mean) / (2 * h), 1e-6) << "seed " << seed;
      EXPECT_NEAR(pred.d_variance[j], (plus.variance - minus.variance) / (2 * h), 1e-6)
          << "seed " << seed;
    }
  }
}

TEST(GpTest, OutputTransformIsMonotoneAndInvertible) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(400 + seed);
    std::lognormal_distribution<double> skewed(0.0, 1.5);
    Eigen::VectorXd y = Eigen::VectorXd::NullaryExpr(30, [&] { return skewed(rng) - 1.0; });
    const OutputTransform tr = FitOutputTransform(y, true);
    ASSERT_TRUE(tr.yeo_johnson);
    // Right-skewed data need lambda < 1 to become symmetric.
    EXPECT_LT(tr.lambda, 1.0) << "seed " << seed;
    Eigen::VectorXd z(y.size());
    for (int i = 0; i < y.size(); ++i) {
      z[i] = tr.Apply(y[i]);
      EXPECT_NEAR(tr.Invert(z[i]), y[i], 1e-9 * (1.0 + std::abs(y[i])));
      const double h = 1e-6;
      EXPECT_NEAR(tr.Derivative(y[i]), (tr.Apply(y[i] + h) - tr.Apply(y[i] - h)) / (2 * h),
                  1e-5 * tr.Derivative(y[i]));
    }
    EXPECT_NEAR(z.mean(), 0.0, 1e-12);
    EXPECT_NEAR((z.array() - z.mean()).square().mean(), 1.0, 1e-9);
    std::vector<int> order(y.size());
    for (int i = 0; i < y.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return y[a] < y[b]; });
    for (int i = 1; i < y.size(); ++i) EXPECT_LT(z[order[i - 1]], z[order[i]]);
  }
}

TEST(GpTest, CholeskyEscalatesJitterAndReportsFailure) {
  // Two identical points and no noise: singular, factorisable with jitter.
  Eigen::MatrixXd x(1, 3);
  x << 0.2, 0.2, 0.7;
  Eigen::VectorXd theta(3);
  theta << std::log(0.3), 0.0, std::log(1e-30);
  const GpModel m =
      ConditionGp(x, Eigen::Vector3d(1.0, 1.0, -1.0), Eigen::VectorXd(), OutputTransform{}, theta);
  EXPECT_GT(m.jitter, 0.0);
  EXPECT_LE(m.jitter, 1e-4);
  // A matrix that is not positive definite for any small jitter.
  Eigen::Matrix2d bad;
  bad << 1.0, 2.0, 2.0, 1.0;
  double jitter = 0.0;
  try {
    CholeskyWithJitter(bad, &jitter);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("2 x 2"), std::string::npos) << e.what();
  }
}

TEST(GpTest, FitRecoversLengthScalesOfFunctionsDrawnFromTheGp) {
  // True length-scales in the unit cube; the second input is nearly irrelevant.
  const Eigen::Vector2d ell_true(0.2, 1.0);
  std::vector<double> ratio0, ratio1;
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(500 + seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::normal_distribution<double> normal;
    const int n = 120;
    Problem p;
    p.x = Eigen::MatrixXd::NullaryExpr(2, n, [&] { return unit(rng); });
    p.theta = Eigen::Vector4d(std::log(ell_true[0]), std::log(ell_true[1]), 0.0, std::log(1e-4));
    p.known = Eigen::VectorXd::Zero(n);
    const Eigen::MatrixXd l = DenseK(p).llt().matrixL();
    GpData data;
    data.x = p.x;
    data.y = l * Eigen::VectorXd::NullaryExpr(n, [&] { return normal(rng); });
    GpOptions options;
    options.power_transform = false;
    const GpModel m = FitGp(data, options, Eigen::VectorXd(), &rng);
    ratio0.push_back(std::exp(m.theta[0]) / ell_true[0]);
    ratio1.push_back(std::exp(m.theta[1]) / ell_true[1]);
    EXPECT_GT(ratio0.back(), 0.6) << "seed " << seed;
    EXPECT_LT(ratio0.back(), 1.6) << "seed " << seed;
    EXPECT_GT(ratio1.back(), 0.35) << "seed " << seed;  // a long length-scale is less determined
  }
  std::sort(ratio0.begin(), ratio0.end());
  std::sort(ratio1.begin(), ratio1.end());
  EXPECT_NEAR(ratio0[kSeeds / 2], 1.0, 0.15);
  EXPECT_NEAR(ratio1[kSeeds / 2], 1.0, 0.35);
}

TEST(GpTest, FitImprovesOnItsStartingPoint) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(600 + seed);
    const Problem p = RandomProblem(3, 20, &rng);
    GpData data{p.x, p.z, Eigen::VectorXd()};
    GpOptions options;
    options.power_transform = false;
    const GpModel m = FitGp(data, options, Eigen::VectorXd(), &rng);
    auto objective = [&](const Eigen::VectorXd& t) {
      return LogMarginalLikelihood(m.x, m.z, Eigen::VectorXd(), t, nullptr) +
             LogPrior(options, t, nullptr);
    };
    EXPECT_GE(objective(m.theta), objective(DefaultTheta(options, 3)) - 1e-9) << "seed " << seed;
    // A stationary point inside the bounds: the gradient is small (relative to its scale there).
    Eigen::VectorXd g, gp;
    LogMarginalLikelihood(m.x, m.z, Eigen::VectorXd(), m.theta, &g);
    LogPrior(options, m.theta, &gp);
    Eigen::VectorXd lb(5), ub(5);
    lb << Eigen::Vector3d::Constant(std::log(options.min_lengthscale)),
        std::log(options.min_signal_var), std::log(options.min_noise_var);
    ub << Eigen::Vector3d::Constant(std::log(options.max_lengthscale)),
        std::log(options.max_signal_var), std::log(options.max_noise_var);
    for (int k = 0; k < 5; ++k) {
      if (m.theta[k] < lb[k] + 1e-6 || m.theta[k] > ub[k] - 1e-6) continue;  // on a bound
      EXPECT_LT(std::abs(g[k] + gp[k]), 1e-2) << "seed " << seed << " theta " << k;
    }
  }
}

}  // namespace
}  // namespace springbok::design
