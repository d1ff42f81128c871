#include "learning/nn/mlp.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <random>

#include "tests/learning/fd.h"
#include "tests/support/alloc_counter.h"

namespace springbok::nn {
namespace {

using testing::Dot;
using testing::ExpectGradientNear;
using testing::FiniteDifferenceGradient;
using testing::RandomMatrix;

MlpShape SmallShape() {
  MlpShape s;
  s.widths = {5, 7, 6, 3};
  s.hidden = Activation::kElu;
  s.output = Activation::kTanh;
  return s;
}

TEST(MlpTest, ForwardIsTheChainOfDenseLayers) {
  std::mt19937_64 rng(1);
  const MlpShape s = SmallShape();
  Vector theta(s.NumParams());
  InitMlp(s, &rng, theta.data());
  const Matrix X = RandomMatrix(4, 5, &rng);
  MlpWorkspace ws;
  const Matrix Y = MlpForward(s, theta.data(), X, &ws);
  Matrix h = X;
  for (int l = 0; l < s.NumLayers(); ++l) {
    Matrix next(4, s.widths[l + 1]);
    DenseForward(s.Layer(l), theta.data() + s.ParamOffset(l), h, next);
    ActivateInPlace(l + 1 == s.NumLayers() ? s.output : s.hidden, next);
    h = next;
  }
  EXPECT_EQ(Y, h);
}

TEST(MlpTest, GradientsMatchFiniteDifferences) {
  std::mt19937_64 rng(2);
  const MlpShape s = SmallShape();
  Vector theta(s.NumParams());
  InitMlp(s, &rng, theta.data());
  const Matrix X = RandomMatrix(4, 5, &rng);
  const Matrix C = RandomMatrix(4, 3, &rng);  // L = sum(C .* MLP(X))
  MlpWorkspace ws;
  auto loss_theta = [&](const Vector& t) { return Dot(C, MlpForward(s, t.data(), X, &ws)); };
  auto loss_x = [&](const Vector& x) {
    return Dot(C, MlpForward(s, theta.data(), ConstMatrixMap(x.data(), 4, 5), &ws));
  };
  const Eigen::VectorXd fd_theta = FiniteDifferenceGradient(loss_theta, theta);
  const Eigen::VectorXd fd_x =
      FiniteDifferenceGradient(loss_x, Eigen::Map<const Vector>(X.data(), X.size()));

  MlpForward(s, theta.data(), X, &ws);
  Vector grad(s.NumParams());
  Matrix dX(4, 5);
  MatrixRef dx_ref(dX);
  MlpBackward(s, theta.data(), X, C, &ws, grad.data(), &dx_ref);
  ExpectGradientNear(grad, fd_theta, "mlp dL/dtheta");
  ExpectGradientNear(Eigen::Map<const Vector>(dX.data(), dX.size()), fd_x, "mlp dL/dX");

  // Input gradient of the last three columns only.
  Matrix dX_tail(4, 3);
  MatrixRef tail_ref(dX_tail);
  MlpBackward(s, theta.data(), X, C, &ws, grad.data(), &tail_ref, 2);
  EXPECT_TRUE(dX_tail.isApprox(dX.rightCols(3), 1e-6f));
}

// Blocks of kRowBlock rows and chunked weight gradients: a batch of many blocks gives the same
// outputs as one row at a time, and the gradient equals the sum of the gradients of its halves.
TEST(MlpTest, LargeBatchAgreesWithPiecesAndDoesNotAllocate) {
  std::mt19937_64 rng(3);
  MlpShape s;
  s.widths = {40, 70, 33, 4};
  Vector theta(s.NumParams());
  InitMlp(s, &rng, theta.data());
  const int B = 3 * kRowBlock + 17;
  const Matrix X = RandomMatrix(B, 40, &rng);
  const Matrix C = RandomMatrix(B, 4, &rng);
  MlpWorkspace ws, ws_row;
  const Matrix Y = MlpForward(s, theta.data(), X, &ws);
  for (int b = 0; b < B; b += 97) {
    const Matrix y = MlpForward(s, theta.data(), X.row(b), &ws_row);
    EXPECT_TRUE(y.isApprox(Y.row(b), 1e-5f)) << "row " << b;
  }
  Vector grad(s.NumParams()), g1(s.NumParams()), g2(s.NumParams());
  MlpForward(s, theta.data(), X, &ws);
  MlpBackward(s, theta.data(), X, C, &ws, grad.data(), nullptr);
  const int half = B / 2;
  MlpForward(s, theta.data(), X.topRows(half), &ws_row);
  MlpBackward(s, theta.data(), X.topRows(half), C.topRows(half), &ws_row, g1.data(), nullptr);
  MlpForward(s, theta.data(), X.bottomRows(B - half), &ws_row);
  MlpBackward(s, theta.data(), X.bottomRows(B - half), C.bottomRows(B - half), &ws_row, g2.data(),
              nullptr);
  EXPECT_LT((grad - g1 - g2).norm(), 1e-4 * grad.norm());

  // Sized workspace: no heap allocation through operator new.
  springbok::testing::AllocationScope scope;
  MlpForward(s, theta.data(), X, &ws);
  MlpBackward(s, theta.data(), X, C, &ws, grad.data(), nullptr);
  EXPECT_EQ(scope.Count(), 0);
}

TEST(MlpTest, BitwiseIdenticalForOneAndTwoThreads) {
  std::mt19937_64 rng(4);
  MlpShape s;
  s.widths = {40, 64, 64, 4};
  Vector theta(s.NumParams());
  InitMlp(s, &rng, theta.data());
  const int B = 5 * kRowBlock + 3;
  const Matrix X = RandomMatrix(B, 40, &rng);
  const Matrix C = RandomMatrix(B, 4, &rng);
  auto run = [&](int threads, Matrix* Y, Vector* grad) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      MlpWorkspace ws;
      *Y = MlpForward(s, theta.data(), X, &ws);
      grad->resize(s.NumParams());
      MlpBackward(s, theta.data(), X, C, &ws, grad->data(), nullptr);
    });
  };
  Matrix y1, y2;
  Vector g1, g2;
  run(1, &y1, &g1);
  run(2, &y2, &g2);
  EXPECT_EQ(y1, y2);
  EXPECT_EQ(g1, g2);
}

TEST(MlpTest, ValidateNamesKey) {
  MlpShape s;
  s.widths = {3, 0, 2};
  try {
    s.Validate("actor_hidden");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actor_hidden[1]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace springbok::nn
