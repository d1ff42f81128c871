// Log expected improvement against direct EI and a 50-digit reference, acquisition gradients
// against finite differences, and the acquisition optimiser against its own candidates.
#include "design/acquisition.h"

#include <gtest/gtest.h>

#include <boost/math/special_functions/erf.hpp>
#include <boost/multiprecision/cpp_bin_float.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "design/sobol.h"

namespace springbok::design {
namespace {

constexpr int kSeeds = 20;

// EI = s (t Phi(t) + phi(t)), t = (best - mean) / s, in plain double arithmetic.
double DirectEi(double mean, double sd, double best) {
  const double t = (best - mean) / sd;
  const double cdf = 0.5 * std::erfc(-t / std::sqrt(2.0));
  const double pdf = std::exp(-0.5 * t * t) / std::sqrt(2.0 * std::numbers::pi);
  return sd * (t * cdf + pdf);
}

// log h(t) in 50 significant digits.
double ReferenceLogH(double t) {
  using Big = boost::multiprecision::cpp_bin_float_50;
  const Big tb = t;
  const Big cdf = boost::math::erfc(-tb / boost::multiprecision::sqrt(Big(2))) / 2;
  const Big pdf = boost::multiprecision::exp(-tb * tb / 2) /
                  boost::multiprecision::sqrt(2 * boost::math::constants::pi<Big>());
  return static_cast<double>(boost::multiprecision::log(pdf + tb * cdf));
}

TEST(AcquisitionTest, LogEiEqualsLogOfEiWhereRepresentable) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> t_dist(-25.0, 6.0), sd_dist(1e-3, 3.0), m_dist(-2, 2);
    for (int k = 0; k < 200; ++k) {
      const double sd = sd_dist(rng), mean = m_dist(rng), t = t_dist(rng);
      const double best = mean + t * sd;
      const double ei = DirectEi(mean, sd, best);
      ASSERT_GT(ei, 1e-250);  // representable, and far from the subnormals
      // Direct EI loses relative accuracy to cancellation as t decreases: about eps / h(t).
      const double tol = 1e-12 + 1e-15 * std::exp(-std::log(ei / sd));
      EXPECT_NEAR(LogExpectedImprovement(mean, sd, best, nullptr, nullptr), std::log(ei),
                  std::min(tol, 1e-6))
          << "seed " << seed << " t " << t;
    }
  }
}

TEST(AcquisitionTest, LogHMatchesHighPrecisionReferenceEverywhere) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(50 + seed);
    std::uniform_real_distribution<double> log_mag(-3.0, 6.0);
    for (int k = 0; k < 30; ++k) {
      const double t = (k % 5 == 0 ? 1.0 : -1.0) * std::pow(10.0, log_mag(rng));
      const double ref = ReferenceLogH(t);
      EXPECT_NEAR(LogH(t, nullptr), ref, 1e-9 * std::max(1.0, std::abs(ref))) << "t " << t;
    }
  }
}

TEST(AcquisitionTest, LogEiStaysFiniteAndMonotoneWherePlainEiUnderflows) {
  // Plain EI underflows to exactly 0 beyond t of about -38.
  EXPECT_EQ(DirectEi(0.0, 1.0, -40.0), 0.0);
  double previous = -std::numeric_limits<double>::infinity();
  for (double t = -1e6; t <= 5.0; t = t < -2.0 ? t * 0.97 : t + 0.01) {
    double slope = 0.0;
    const double v = LogH(t, &slope);
    ASSERT_TRUE(std::isfinite(v)) << "t " << t;
    ASSERT_GT(v, previous) << "t " << t;
    ASSERT_GT(slope, 0.0) << "t " << t;
    previous = v;
  }
  // Log EI in the mean: decreasing as the mean grows past the incumbent.
  double last = std::numeric_limits<double>::infinity();
  for (double mean = 0.0; mean < 1e4; mean = 2.0 * mean + 1.0) {
    const double v = LogExpectedImprovement(mean, 1.0, 0.0, nullptr, nullptr);
    ASSERT_TRUE(std::isfinite(v));
    ASSERT_LT(v, last);
    last = v;
  }
}

TEST(AcquisitionTest, LogHDerivativeMatchesFiniteDifferences) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(80 + seed);
    std::uniform_real_distribution<double> t_dist(-60.0, 8.0);
    for (int k = 0; k < 20; ++k) {
      const double t = t_dist(rng), h = 1e-5 * std::max(1.0, std::abs(t));
      double slope = 0.0;
      LogH(t, &slope);
      const double fd = (LogH(t + h, nullptr) - LogH(t - h, nullptr)) / (2 * h);
      EXPECT_NEAR(slope, fd, 1e-6 * std::max(1.0, std::abs(fd))) << "t " << t;
    }
  }
}

GpModel RandomModel(int d, int n, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::MatrixXd x = Eigen::MatrixXd::NullaryExpr(d, n, [&] { return unit(*rng); });
  Eigen::VectorXd z(n);
  for (int i = 0; i < n; ++i) z[i] = std::sin(6.0 * x(0, i)) + x.col(i).squaredNorm();
  z = (z.array() - z.mean()) / std::sqrt((z.array() - z.mean()).square().mean());
  Eigen::VectorXd theta(d + 2);
  theta.head(d).setConstant(std::log(0.3));
  theta[d] = 0.0;
  theta[d + 1] = std::log(1e-4);
  return ConditionGp(x, z, Eigen::VectorXd(), OutputTransform{}, theta);
}

TEST(AcquisitionTest, AcquisitionGradientsMatchFiniteDifferences) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(100 + seed);
    const int d = 1 + seed % 5;
    const GpModel m = RandomModel(d, 15, &rng);
    std::uniform_real_distribution<double> unit(0.05, 0.95);
    for (AcquisitionKind kind : {AcquisitionKind::kLogEi, AcquisitionKind::kUcb}) {
      AcquisitionParams params;
      params.kind = kind;
      params.incumbent = m.z.minCoeff() - 0.5 * (seed % 3);  // includes the far tail
      const Eigen::VectorXd u = Eigen::VectorXd::NullaryExpr(d, [&] { return unit(rng); });
      GpWorkspace work;
      Eigen::VectorXd grad;
      Acquisition(m, params, u, &grad, &work);
      for (int j = 0; j < d; ++j) {
        Eigen::VectorXd up = u, um = u;
        const double h = 1e-6;
        up[j] += h, um[j] -= h;
        const double fd = (Acquisition(m, params, up, nullptr, &work) -
                           Acquisition(m, params, um, nullptr, &work)) /
                          (2 * h);
        EXPECT_NEAR(grad[j], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "seed " << seed;
      }
    }
  }
}

TEST(AcquisitionTest, OptimiserBeatsADenserCandidateSetUnderTheConstraint) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(200 + seed);
    const int d = 2 + seed % 3;
    const GpModel m = RandomModel(d, 12, &rng);
    AcquisitionParams params;
    params.incumbent = m.z.minCoeff();
    // Feasible: inside the ball of radius 0.4 around the cube's centre.
    const UnitFeasibility feasible = [](const Eigen::VectorXd& u) {
      return (u.array() - 0.5).matrix().norm() <= 0.4;
    };
    const AcquisitionOptimum best =
        MaximizeAcquisition(m, params, feasible, m.x.leftCols(2), m.x,
                            Eigen::VectorXd::Constant(m.size(), 1e-6), {}, seed);
    EXPECT_TRUE(feasible(best.u)) << "seed " << seed;
    GpWorkspace work;
    EXPECT_NEAR(best.value, Acquisition(m, params, best.u, nullptr, &work), 1e-12);
    // No feasible point of a fresh Sobol set four times larger than the optimiser's scores higher.
    const Eigen::MatrixXd check = ScrambledSobol(d, 999 + seed).Points(0, 4096);
    for (int c = 0; c < check.cols(); ++c) {
      if (!feasible(check.col(c))) continue;
      ASSERT_LE(Acquisition(m, params, check.col(c), nullptr, &work), best.value + 1e-9)
          << "seed " << seed << " candidate " << check.col(c).transpose() << " best "
          << best.u.transpose();
    }
  }
}

TEST(AcquisitionTest, OptimiserKeepsAwayFromAvoidedPoints) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    std::mt19937_64 rng(300 + seed);
    const int d = 2 + seed % 3;
    const GpModel m = RandomModel(d, 12, &rng);
    AcquisitionParams params;
    params.kind = seed % 2 ? AcquisitionKind::kUcb : AcquisitionKind::kLogEi;
    params.incumbent = m.z.minCoeff();
    const AcquisitionOptimum best =
        MaximizeAcquisition(m, params, nullptr, m.x.leftCols(2), m.x,
                            Eigen::VectorXd::Constant(m.size(), 0.05), {}, seed);
    for (int i = 0; i < m.size(); ++i) {
      EXPECT_GE((m.x.col(i) - best.u).norm(), 0.05) << "seed " << seed;
    }
  }
}

}  // namespace
}  // namespace springbok::design
