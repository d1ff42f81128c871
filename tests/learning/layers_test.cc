#include "learning/nn/layers.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/learning/fd.h"

namespace springbok::nn {
namespace {

using testing::Dot;
using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;
using testing::RandomMatrix;

TEST(DenseTest, ForwardMatchesLoopInDouble) {
  std::mt19937_64 rng(1);
  const DenseShape s{5, 3};
  Vector theta(s.NumParams());
  InitDense(s, &rng, theta.data());
  const Matrix X = RandomMatrix(4, 5, &rng);
  Matrix Y(4, 3);
  DenseForward(s, theta.data(), X, Y);
  for (int b = 0; b < 4; ++b) {
    for (int j = 0; j < 3; ++j) {
      double y = theta[s.in * s.out + j];
      for (int i = 0; i < 5; ++i) y += double{X(b, i)} * theta[i * s.out + j];
      EXPECT_NEAR(Y(b, j), y, 1e-6);
    }
  }
}

TEST(DenseTest, InitIsUniformWithinPyTorchBound) {
  std::mt19937_64 rng(2);
  const DenseShape s{64, 32};
  Vector theta(s.NumParams());
  InitDense(s, &rng, theta.data());
  EXPECT_LE(theta.cwiseAbs().maxCoeff(), 1.0f / 8.0f);
  EXPECT_GT(theta.cwiseAbs().maxCoeff(), 0.95f / 8.0f);
  EXPECT_NEAR(theta.mean(), 0.0, 0.01);
}

TEST(DenseTest, GradientsMatchFiniteDifferences) {
  std::mt19937_64 rng(3);
  const DenseShape s{5, 3};
  Vector theta(s.NumParams());
  InitDense(s, &rng, theta.data());
  const Matrix X = RandomMatrix(4, 5, &rng);
  const Matrix C = RandomMatrix(4, 3, &rng);  // L = sum(C .* Y)
  Matrix Y(4, 3);
  auto loss_theta = [&](const Vector& t) {
    DenseForward(s, t.data(), X, Y);
    return Dot(C, Y);
  };
  Vector grad(s.NumParams());
  DenseBackwardParams(s, X, C, grad.data());
  ExpectGradientNear(grad, FiniteDifferenceGradient(loss_theta, theta), "dense dL/dtheta");

  Matrix dX(4, 5);
  DenseBackwardInput(s, theta.data(), C, dX);
  auto loss_x = [&](const Vector& x) {
    DenseForward(s, theta.data(), ConstMatrixMap(x.data(), 4, 5), Y);
    return Dot(C, Y);
  };
  const Vector x = Eigen::Map<const Vector>(X.data(), X.size());
  ExpectGradientNear(Eigen::Map<const Vector>(dX.data(), dX.size()),
                     FiniteDifferenceGradient(loss_x, x), "dense dL/dX");
}

class ActivationTest : public ::testing::TestWithParam<Activation> {};

TEST_P(ActivationTest, ForwardMatchesDefinition) {
  std::mt19937_64 rng(4);
  const Matrix Z = RandomMatrix(3, 7, &rng, 3.0f);
  Matrix Y = Z;
  ActivateInPlace(GetParam(), Y);
  for (Eigen::Index i = 0; i < Z.size(); ++i) {
    const double z = Z.data()[i];
    double want = z;
    if (GetParam() == Activation::kElu) want = z > 0 ? z : std::expm1(z);
    if (GetParam() == Activation::kTanh) want = std::tanh(z);
    EXPECT_NEAR(Y.data()[i], want, 1e-6) << "z = " << z;
  }
}

TEST_P(ActivationTest, BackwardMatchesFiniteDifferences) {
  std::mt19937_64 rng(5);
  const Matrix Z = RandomMatrix(3, 7, &rng, 3.0f);
  const Matrix C = RandomMatrix(3, 7, &rng);
  auto loss = [&](const Vector& z) {
    Matrix Y = ConstMatrixMap(z.data(), 3, 7);
    ActivateInPlace(GetParam(), Y);
    return Dot(C, Y);
  };
  Matrix Y = Z;
  ActivateInPlace(GetParam(), Y);
  Matrix dZ = C;
  ActivationBackwardInPlace(GetParam(), Y, dZ);
  ExpectGradientNear(
      Eigen::Map<const Vector>(dZ.data(), dZ.size()),
      FiniteDifferenceGradient(loss, Eigen::Map<const Vector>(Z.data(), Z.size()), 1e-3f),
      std::string(ActivationName(GetParam())));
}

INSTANTIATE_TEST_SUITE_P(All, ActivationTest,
                         ::testing::Values(Activation::kIdentity, Activation::kElu,
                                           Activation::kTanh));

TEST(ActivationTest, ParseRoundTripsAndNamesBadValue) {
  for (Activation a : {Activation::kIdentity, Activation::kElu, Activation::kTanh}) {
    EXPECT_EQ(ParseActivation(ActivationName(a), "k"), a);
  }
  try {
    ParseActivation("relu", "actor.activation");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actor.activation"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("relu"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace springbok::nn
