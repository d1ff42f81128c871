// Gated recurrent unit (Cho et al., 2014), single or stacked, with backpropagation through time
// over a batch of sequences with episode resets. Gate equations as in PyTorch's nn.GRU:
//
//   r_t = sigmoid(x_t W_ir + b_ir + h_{t-1} W_hr + b_hr)
//   z_t = sigmoid(x_t W_iz + b_iz + h_{t-1} W_hz + b_hz)
//   n_t = tanh(x_t W_in + b_in + r_t .* (h_{t-1} W_hn + b_hn))
//   h_t = (1 - z_t) .* n_t + z_t .* h_{t-1}
//
// with h_{t-1} replaced by 0 where an episode starts at step t. Layer l > 0 takes layer l-1's
// outputs h_t as its input x_t.
//
// Batch layout: T steps of B sequences are one (T*B x features) matrix, time-major: row t*B + b is
// step t of sequence b. Initial hidden states are (layers*B x H), row l*B + b.
// Parameters of layer l, back to back in theta: W_i (in_l x 3H), b_i (3H), W_h (H x 3H), b_h (3H),
// row-major, gate columns ordered [r | z | n]; all uniform in [-1/sqrt(H), 1/sqrt(H)] at init.
//
// Per layer the input projection x W_i (all T*B rows), the weight gradients X^T dG_i and
// H_prev^T dG_h, and the input gradient dG_i W_i^T are each one GEMM over all T*B rows; only the
// recurrent product h_{t-1} W_h is done step by step. Blocks of sequences run their recurrences in
// parallel; the partitions are fixed, so results do not depend on the thread count.
#pragma once

#include <random>
#include <vector>

#include "learning/nn/types.h"

namespace springbok::nn {

struct GruShape {
  int input = 0;   ///< features of x_t.
  int hidden = 0;  ///< H, features of h_t.
  int layers = 1;  ///< stacked layers.

  int LayerInput(int l) const { return l == 0 ? input : hidden; }
  int LayerParams(int l) const { return (LayerInput(l) + hidden + 2) * 3 * hidden; }
  int ParamOffset(int l) const;
  int NumParams() const { return ParamOffset(layers); }
  /// Throws std::invalid_argument naming `key` on a size < 1.
  void Validate(const char* key) const;
};

/// Buffers of one layer over T*B rows.
struct GruLayerBuffers {
  Matrix xg;     ///< x W_i + b_i (T*B x 3H).
  Matrix hg;     ///< h_prev W_h + b_h (T*B x 3H).
  Matrix gates;  ///< [r | z | n] (T*B x 3H).
  Matrix h;      ///< outputs h_t (T*B x H).
  Matrix hprev;  ///< h_{t-1} after resets (T*B x H).
  Matrix dh;     ///< dL/dh_t from above, i.e. not through time (T*B x H).
  Matrix dxg;    ///< dL/d(x W_i + b_i) (T*B x 3H).
  Matrix dhg;    ///< dL/d(h_prev W_h + b_h) (T*B x 3H).
};

struct GruWorkspace {
  int steps = 0;      ///< T
  int sequences = 0;  ///< B
  std::vector<GruLayerBuffers> layer;
  Matrix carry;  ///< dL/dh_{t-1} through time (B x H).
  Matrix tmp;    ///< scratch (B x H).

  /// Sizes every buffer for T steps of B sequences; no-op when already that size.
  void Resize(const GruShape& shape, int steps, int sequences);
};

/// Uniform in [-1/sqrt(H), 1/sqrt(H)], in storage order (PyTorch's default for nn.GRU).
void InitGru(const GruShape& shape, std::mt19937_64* rng, float* theta);

/// Forward over X (T*B x input) from initial states h0 (layers*B x H). starts (T x B): nonzero
/// where an episode starts at step t, so h_{t-1} = 0 there. Returns the top layer's outputs (T*B x
/// H); layer l's final state is ws->layer[l].h.middleRows((T-1)*B, B).
const Matrix& GruForward(const GruShape& shape, const float* theta, const ConstMatrixRef& X,
                         const ConstMatrixRef& h0, const ConstMatrixRef& starts, int steps,
                         GruWorkspace* ws);

/// Backpropagation through time after GruForward on the same inputs: d_out = dL/d(top outputs)
/// (T*B x H). Writes dL/dtheta into grad (overwritten) and, when not null, dL/dX (T*B x input) into
/// *dX and dL/dh0 (layers*B x H) into *dh0, both sized by the caller.
void GruBackward(const GruShape& shape, const float* theta, const ConstMatrixRef& X,
                 const ConstMatrixRef& starts, const ConstMatrixRef& d_out, GruWorkspace* ws,
                 float* grad, MatrixRef* dX, MatrixRef* dh0);

}  // namespace springbok::nn
