// Dense (affine) layer and element-wise activations: the building blocks of mlp.h and gru.h.
//
// A dense layer maps a batch X (B x in) to Y = X W + 1 b^T (B x out). Its parameters live in a flat
// float array theta: W (in x out, row-major) followed by b (out). Forward and each half of the
// backward pass are one Eigen matrix product (GEMM).
#pragma once

#include <cstdint>
#include <random>
#include <string_view>

#include "learning/nn/types.h"

namespace springbok::nn {

/// Shape of one dense layer; the layer's parameters are in * out weights then out biases.
struct DenseShape {
  int in = 0;
  int out = 0;
  int NumParams() const { return in * out + out; }
};

/// W (in x out) inside theta.
inline ConstMatrixMap DenseWeights(const DenseShape& s, const float* theta) {
  return ConstMatrixMap(theta, s.in, s.out);
}
/// b (1 x out) inside theta.
inline Eigen::Map<const RowVector> DenseBias(const DenseShape& s, const float* theta) {
  return Eigen::Map<const RowVector>(theta + s.in * s.out, s.out);
}

/// PyTorch's default nn.Linear initialisation: every weight and bias uniform in
/// [-1/sqrt(in), 1/sqrt(in)], drawn in storage order from `rng`.
void InitDense(const DenseShape& s, std::mt19937_64* rng, float* theta);

/// Y = X W + 1 b^T. X (B x in), Y (B x out), sized by the caller.
void DenseForward(const DenseShape& s, const float* theta, const ConstMatrixRef& X, MatrixRef Y);

/// Parameter gradient of a loss L given dY = dL/dY (B x out): dL/dW = X^T dY (in x out) and
/// dL/db = 1^T dY, written (not accumulated) into grad, laid out like theta.
void DenseBackwardParams(const DenseShape& s, const ConstMatrixRef& X, const ConstMatrixRef& dY,
                         float* grad);

/// Input gradient dL/dX = dY W^T (B x in).
void DenseBackwardInput(const DenseShape& s, const float* theta, const ConstMatrixRef& dY,
                        MatrixRef dX);

/// Element-wise activation f. ELU: f(z) = z for z > 0, exp(z) - 1 otherwise (alpha = 1).
/// tanh: f(z) = tanh(z). Identity: f(z) = z.
enum class Activation : std::uint8_t { kIdentity = 0, kElu = 1, kTanh = 2 };

/// "identity", "elu", "tanh".
std::string_view ActivationName(Activation a);
/// Inverse of ActivationName; throws std::invalid_argument naming `key` and the bad value.
Activation ParseActivation(std::string_view name, std::string_view key);

/// Z <- f(Z).
void ActivateInPlace(Activation a, MatrixRef Z);

/// dZ = dY .* f'(z), with f' written in terms of the output y = f(z) so that only outputs need
/// storing: ELU f' = 1 if y > 0 else y + 1; tanh f' = 1 - y^2. dY is overwritten with dZ.
void ActivationBackwardInPlace(Activation a, const ConstMatrixRef& Y, MatrixRef dY);

}  // namespace springbok::nn
