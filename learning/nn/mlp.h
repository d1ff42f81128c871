// Multilayer perceptron of any widths: widths = {in, h_1, ..., h_k, out}, each hidden layer a
// dense layer followed by the hidden activation, the last one followed by the output activation.
//
// Params are (MlpShape, theta): theta holds the layers' DenseShape parameter blocks back to back
// (layers.h), so one flat vector can serve any number of threads, each with its own MlpWorkspace.
//
// Parallelism: the forward pass and the backpropagation of deltas run over fixed blocks of
// kRowBlock samples (each block through all layers, so its activations stay in cache); the weight
// gradients dW_l = Y_{l-1}^T dZ_l are then computed over fixed chunks of W_l's rows, each a GEMM
// over the whole batch. Neither partition depends on the thread count, so the results are bitwise
// identical for any number of threads.
#pragma once

#include <random>
#include <vector>

#include "learning/nn/layers.h"

namespace springbok::nn {

struct MlpShape {
  std::vector<int> widths;                    ///< {in, hidden..., out}; at least two entries.
  Activation hidden = Activation::kElu;       ///< after every layer but the last.
  Activation output = Activation::kIdentity;  ///< after the last layer.

  int NumLayers() const { return static_cast<int>(widths.size()) - 1; }
  int in() const { return widths.front(); }
  int out() const { return widths.back(); }
  DenseShape Layer(int l) const { return {widths[l], widths[l + 1]}; }
  /// Offset of layer l's parameters in theta.
  int ParamOffset(int l) const;
  int NumParams() const { return ParamOffset(NumLayers()); }
  /// Throws std::invalid_argument naming `key` if there are fewer than two widths or one is < 1.
  void Validate(const char* key) const;
};

/// Buffers of one forward/backward pass at a fixed batch size; sized on first use or when the
/// batch size changes, then reused without allocation.
struct MlpWorkspace {
  std::vector<Matrix> y;   ///< y[l]: output of layer l after its activation (B x widths[l+1]).
  std::vector<Matrix> dz;  ///< dz[l]: dL/d(pre-activation of layer l) (B x widths[l+1]).

  void Resize(const MlpShape& shape, int batch);
};

/// Initialises every layer with InitDense, in layer order.
void InitMlp(const MlpShape& shape, std::mt19937_64* rng, float* theta);

/// Forward pass over the batch X (B x in); returns the output y.back() (B x out).
const Matrix& MlpForward(const MlpShape& shape, const float* theta, const ConstMatrixRef& X,
                         MlpWorkspace* ws);

/// Backward pass after MlpForward on the same X: given d_out = dL/dOutput (B x out), writes
/// dL/dtheta into grad (NumParams, overwritten) and, if dX is not null, the input gradient of the
/// columns from dx_first_col on, dL/dX[:, dx_first_col:] (B x (in - dx_first_col)), into *dX
/// (sized by the caller).
void MlpBackward(const MlpShape& shape, const float* theta, const ConstMatrixRef& X,
                 const ConstMatrixRef& d_out, MlpWorkspace* ws, float* grad, MatrixRef* dX,
                 int dx_first_col = 0);

}  // namespace springbok::nn
