#include "learning/nn/layers.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace springbok::nn {

void InitDense(const DenseShape& s, std::mt19937_64* rng, float* theta) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(s.in));
  for (int i = 0; i < s.NumParams(); ++i) {
    // 53-bit uniform in [0, 1) from one draw, so the stream does not depend on the library.
    const double u = static_cast<double>((*rng)() >> 11) * 0x1.0p-53;
    theta[i] = static_cast<float>((2.0 * u - 1.0) * bound);
  }
}

void DenseForward(const DenseShape& s, const float* theta, const ConstMatrixRef& X, MatrixRef Y) {
  Y.noalias() = X * DenseWeights(s, theta);
  Y.rowwise() += DenseBias(s, theta);
}

void DenseBackwardParams(const DenseShape& s, const ConstMatrixRef& X, const ConstMatrixRef& dY,
                         float* grad) {
  MatrixMap dW(grad, s.in, s.out);
  dW.noalias() = X.transpose() * dY;
  Eigen::Map<RowVector>(grad + s.in * s.out, s.out) = dY.colwise().sum();
}

void DenseBackwardInput(const DenseShape& s, const float* theta, const ConstMatrixRef& dY,
                        MatrixRef dX) {
  dX.noalias() = dY * DenseWeights(s, theta).transpose();
}

std::string_view ActivationName(Activation a) {
  switch (a) {
    case Activation::kIdentity:
      return "identity";
    case Activation::kElu:
      return "elu";
    case Activation::kTanh:
      return "tanh";
  }
  return "unknown";
}

Activation ParseActivation(std::string_view name, std::string_view key) {
  for (Activation a : {Activation::kIdentity, Activation::kElu, Activation::kTanh}) {
    if (name == ActivationName(a)) return a;
  }
  throw std::invalid_argument(std::string(key) + ": unknown activation '" + std::string(name) +
                              "' (expected identity, elu or tanh)");
}

void ActivateInPlace(Activation a, MatrixRef Z) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kElu:
      // max(z, 0) + exp(min(z, 0)) - 1: the same function, branch-free and vectorised (Eigen's
      // select() is evaluated one scalar at a time; this form made the actor's pass 1.3x faster).
      Z = Z.array().max(0.0f) + (Z.array().min(0.0f).exp() - 1.0f);
      return;
    case Activation::kTanh:
      Z = Z.array().tanh();
      return;
  }
}

void ActivationBackwardInPlace(Activation a, const ConstMatrixRef& Y, MatrixRef dY) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kElu:
      // f' = 1 for y > 0, y + 1 otherwise: min(y, 0) + 1.
      dY.array() *= Y.array().min(0.0f) + 1.0f;
      return;
    case Activation::kTanh:
      dY.array() *= 1.0f - Y.array().square();
      return;
  }
}

}  // namespace springbok::nn
