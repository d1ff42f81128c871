#include "learning/nn/gru.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <random>

#include "tests/learning/fd.h"
#include "tests/support/alloc_counter.h"

namespace springbok::nn {
namespace {

using testing::Dot;
using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;
using testing::RandomMatrix;

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// One step of one layer written out in double, gate by gate.
Eigen::VectorXd ReferenceStep(const GruShape& s, const float* theta, const Eigen::VectorXd& x,
                              const Eigen::VectorXd& h) {
  const int in = s.input, H = s.hidden;
  auto Wi = [&](int i, int j) { return double{theta[i * 3 * H + j]}; };
  auto bi = [&](int j) { return double{theta[in * 3 * H + j]}; };
  auto Wh = [&](int i, int j) { return double{theta[(in + 1) * 3 * H + i * 3 * H + j]}; };
  auto bh = [&](int j) { return double{theta[(in + 1 + H) * 3 * H + j]}; };
  Eigen::VectorXd out(H);
  for (int k = 0; k < H; ++k) {
    double ar = bi(k) + bh(k), az = bi(H + k) + bh(H + k), xn = bi(2 * H + k), hn = bh(2 * H + k);
    for (int i = 0; i < in; ++i) {
      ar += x[i] * Wi(i, k);
      az += x[i] * Wi(i, H + k);
      xn += x[i] * Wi(i, 2 * H + k);
    }
    for (int i = 0; i < H; ++i) {
      ar += h[i] * Wh(i, k);
      az += h[i] * Wh(i, H + k);
      hn += h[i] * Wh(i, 2 * H + k);
    }
    const double r = Sigmoid(ar), z = Sigmoid(az), n = std::tanh(xn + r * hn);
    out[k] = (1 - z) * n + z * h[k];
  }
  return out;
}

TEST(GruTest, StepMatchesGateEquationsInDouble) {
  std::mt19937_64 rng(1);
  const GruShape s{4, 5, 1};
  Vector theta(s.NumParams());
  InitGru(s, &rng, theta.data());
  const int T = 3, B = 2;
  const Matrix X = RandomMatrix(T * B, 4, &rng);
  const Matrix h0 = RandomMatrix(B, 5, &rng);
  Matrix starts = Matrix::Zero(T, B);
  starts(2, 1) = 1.0f;  // sequence 1 restarts at step 2
  GruWorkspace ws;
  const Matrix H = GruForward(s, theta.data(), X, h0, starts, T, &ws);
  for (int b = 0; b < B; ++b) {
    Eigen::VectorXd h = h0.row(b).transpose().cast<double>();
    for (int t = 0; t < T; ++t) {
      if (starts(t, b) != 0) h.setZero();
      h = ReferenceStep(s, theta.data(), X.row(t * B + b).transpose().cast<double>(), h);
      for (int k = 0; k < 5; ++k) EXPECT_NEAR(H(t * B + b, k), h[k], 1e-5) << t << " " << b;
    }
  }
}

// 20 steps, 3 sequences, resets in the middle of two of them, two stacked layers: parameter,
// input and initial-state gradients against central differences.
class GruGradientTest : public ::testing::TestWithParam<int> {};

TEST_P(GruGradientTest, BpttMatchesFiniteDifferences) {
  std::mt19937_64 rng(2);
  const GruShape s{4, 5, GetParam()};
  Vector theta(s.NumParams());
  InitGru(s, &rng, theta.data());
  const int T = 20, B = 3;
  const Matrix X = RandomMatrix(T * B, 4, &rng);
  const Matrix h0 = RandomMatrix(s.layers * B, 5, &rng, 0.5f);
  Matrix starts = Matrix::Zero(T, B);
  starts(10, 0) = 1.0f;
  starts(7, 2) = 1.0f;
  const Matrix C = RandomMatrix(T * B, 5, &rng);  // L = sum(C .* H)
  GruWorkspace ws;
  auto loss_theta = [&](const Vector& t) {
    return Dot(C, GruForward(s, t.data(), X, h0, starts, T, &ws));
  };
  auto loss_x = [&](const Vector& x) {
    return Dot(C,
               GruForward(s, theta.data(), ConstMatrixMap(x.data(), T * B, 4), h0, starts, T, &ws));
  };
  auto loss_h0 = [&](const Vector& h) {
    return Dot(C, GruForward(s, theta.data(), X, ConstMatrixMap(h.data(), s.layers * B, 5), starts,
                             T, &ws));
  };
  const Eigen::VectorXd fd_theta = FiniteDifferenceGradient(loss_theta, theta);
  const Eigen::VectorXd fd_x =
      FiniteDifferenceGradient(loss_x, Eigen::Map<const Vector>(X.data(), X.size()));
  const Eigen::VectorXd fd_h0 =
      FiniteDifferenceGradient(loss_h0, Eigen::Map<const Vector>(h0.data(), h0.size()));

  GruForward(s, theta.data(), X, h0, starts, T, &ws);
  Vector grad(s.NumParams());
  Matrix dX(T * B, 4), dh0(s.layers * B, 5);
  MatrixRef dx_ref(dX), dh0_ref(dh0);
  GruBackward(s, theta.data(), X, starts, C, &ws, grad.data(), &dx_ref, &dh0_ref);
  ExpectGradientNear(grad, fd_theta, "gru dL/dtheta");
  ExpectGradientNear(Eigen::Map<const Vector>(dX.data(), dX.size()), fd_x, "gru dL/dX");
  ExpectGradientNear(Eigen::Map<const Vector>(dh0.data(), dh0.size()), fd_h0, "gru dL/dh0");
  // Sequence 0 restarts at step 10 in every layer, so its initial state cannot reach the loss
  // after step 9, but it does before: its gradient is non-zero.
  EXPECT_GT(dh0.row(0).norm(), 1e-3);
}

INSTANTIATE_TEST_SUITE_P(Layers, GruGradientTest, ::testing::Values(1, 2));

TEST(GruTest, ResetEqualsFreshStart) {
  std::mt19937_64 rng(3);
  const GruShape s{3, 6, 2};
  Vector theta(s.NumParams());
  InitGru(s, &rng, theta.data());
  const int T = 12, B = 1, t_reset = 5;
  const Matrix X = RandomMatrix(T * B, 3, &rng);
  const Matrix h0 = RandomMatrix(s.layers * B, 6, &rng);
  Matrix starts = Matrix::Zero(T, B);
  starts(t_reset, 0) = 1.0f;
  GruWorkspace ws, ws_fresh;
  const Matrix H = GruForward(s, theta.data(), X, h0, starts, T, &ws);
  const Matrix fresh =
      GruForward(s, theta.data(), X.bottomRows(T - t_reset), Matrix::Zero(s.layers, 6),
                 Matrix::Zero(T - t_reset, 1), T - t_reset, &ws_fresh);
  EXPECT_EQ(H.bottomRows(T - t_reset), fresh);
}

TEST(GruTest, ManySequencesThreadIndependentAndAllocationFree) {
  std::mt19937_64 rng(4);
  const GruShape s{16, 32, 2};
  Vector theta(s.NumParams());
  InitGru(s, &rng, theta.data());
  const int T = 8, B = 100;  // several sequence blocks and row blocks
  const Matrix X = RandomMatrix(T * B, 16, &rng);
  const Matrix h0 = Matrix::Zero(s.layers * B, 32);
  Matrix starts = Matrix::Zero(T, B);
  for (int b = 0; b < B; b += 7) starts(b % T, b) = 1.0f;
  const Matrix C = RandomMatrix(T * B, 32, &rng);
  auto run = [&](int threads, Matrix* H, Vector* grad) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      GruWorkspace ws;
      *H = GruForward(s, theta.data(), X, h0, starts, T, &ws);
      grad->resize(s.NumParams());
      GruBackward(s, theta.data(), X, starts, C, &ws, grad->data(), nullptr, nullptr);
      springbok::testing::AllocationScope scope;
      GruForward(s, theta.data(), X, h0, starts, T, &ws);
      GruBackward(s, theta.data(), X, starts, C, &ws, grad->data(), nullptr, nullptr);
      EXPECT_EQ(scope.Count(), 0);
    });
  };
  Matrix h1, h2;
  Vector g1, g2;
  run(1, &h1, &g1);
  run(2, &h2, &g2);
  EXPECT_EQ(h1, h2);
  EXPECT_EQ(g1, g2);
}

}  // namespace
}  // namespace springbok::nn
