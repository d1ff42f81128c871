// Finite-difference gradient checks for the float32 networks of learning/nn and learning/ppo.
//
// The networks run in float, so a loss L(theta) carries rounding noise of about 1e-7 relative per
// output; summed over the few outputs these tests use, |noise| ~ 1e-6. A central difference with
// step h has noise ~1e-6 / h and truncation error ~h^2 |L'''| / 6; h = 1e-2 balances them at
// ~1e-4, so entries are compared with tolerance atol + rtol |g| (atol 2e-3, rtol 1e-2 unless a
// test says otherwise), and the whole vector with ||fd - g|| / ||g|| < 5e-3. A wrong term in a
// backward pass gives errors of the order of |g| itself (0.1 - 1 here), far outside these.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <random>
#include <string>

#include "learning/nn/types.h"

namespace springbok::testing {

/// A rows x cols float matrix with entries uniform in [-scale, scale].
inline nn::Matrix RandomMatrix(int rows, int cols, std::mt19937_64* rng, float scale = 1.0f) {
  std::uniform_real_distribution<float> u(-scale, scale);
  nn::Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(*rng);
  return m;
}

/// sum_ij a_ij b_ij in double: the scalar test loss <a, b> of a network output a.
inline double Dot(const nn::Matrix& a, const nn::Matrix& b) {
  return (a.cast<double>().array() * b.cast<double>().array()).sum();
}

/// Central differences (L(theta + h e_i) - L(theta - h e_i)) / 2h, in double, of loss(theta).
template <typename Loss>
Eigen::VectorXd FiniteDifferenceGradient(const Loss& loss, Eigen::VectorXf theta, float h = 1e-2f) {
  Eigen::VectorXd g(theta.size());
  for (Eigen::Index i = 0; i < theta.size(); ++i) {
    const float x = theta[i];
    theta[i] = x + h;
    const double plus = loss(theta);
    theta[i] = x - h;
    const double minus = loss(theta);
    theta[i] = x;
    // The perturbation actually applied in float.
    g[i] = (plus - minus) / (static_cast<double>(x + h) - static_cast<double>(x - h));
  }
  return g;
}

inline void ExpectGradientNear(const Eigen::VectorXf& analytic, const Eigen::VectorXd& fd,
                               const std::string& what, double atol = 2e-3, double rtol = 1e-2) {
  ASSERT_EQ(analytic.size(), fd.size()) << what;
  const Eigen::VectorXd a = analytic.cast<double>();
  int bad = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    if (std::abs(a[i] - fd[i]) > atol + rtol * std::abs(fd[i])) {
      if (++bad <= 5) {
        ADD_FAILURE() << what << ": d/dtheta[" << i << "] analytic " << a[i] << ", finite "
                      << "difference " << fd[i];
      }
    }
  }
  EXPECT_EQ(bad, 0) << what << ": " << bad << " of " << a.size() << " entries off";
  ASSERT_GT(fd.norm(), 1e-3) << what << ": degenerate test, gradient is ~0";
  EXPECT_LT((a - fd).norm() / fd.norm(), 5e-3) << what;
}

}  // namespace springbok::testing
