#include "learning/nn/mlp.h"

#include <stdexcept>
#include <string>

namespace springbok::nn {
namespace {

// Rows of W_l per weight-gradient task, each a GEMM over the whole batch. Every task packs dZ_l
// anew, so the chunks are large; 128 still gives the 2-thread pool 10 tasks for the actor.
constexpr int kGradRowChunk = 128;

}  // namespace

int MlpShape::ParamOffset(int l) const {
  int offset = 0;
  for (int k = 0; k < l; ++k) offset += Layer(k).NumParams();
  return offset;
}

void MlpShape::Validate(const char* key) const {
  if (widths.size() < 2) {
    throw std::invalid_argument(std::string(key) + ": an MLP needs at least an input and an " +
                                "output width, got " + std::to_string(widths.size()) + " widths");
  }
  for (size_t i = 0; i < widths.size(); ++i) {
    if (widths[i] < 1) {
      throw std::invalid_argument(std::string(key) + "[" + std::to_string(i) +
                                  "]: width must be >= 1, got " + std::to_string(widths[i]));
    }
  }
}

void MlpWorkspace::Resize(const MlpShape& shape, int batch) {
  const int L = shape.NumLayers();
  y.resize(L);
  dz.resize(L);
  for (int l = 0; l < L; ++l) {
    y[l].resize(batch, shape.widths[l + 1]);
    dz[l].resize(batch, shape.widths[l + 1]);
  }
}

void InitMlp(const MlpShape& shape, std::mt19937_64* rng, float* theta) {
  for (int l = 0; l < shape.NumLayers(); ++l) {
    InitDense(shape.Layer(l), rng, theta + shape.ParamOffset(l));
  }
}

const Matrix& MlpForward(const MlpShape& shape, const float* theta, const ConstMatrixRef& X,
                         MlpWorkspace* ws) {
  const int L = shape.NumLayers();
  const int B = static_cast<int>(X.rows());
  ws->Resize(shape, B);
  ForEachBlock(B, kRowBlock, [&](int r0, int r1) {
    for (int l = 0; l < L; ++l) {
      auto out = ws->y[l].middleRows(r0, r1 - r0);
      if (l == 0) {
        DenseForward(shape.Layer(0), theta, X.middleRows(r0, r1 - r0), out);
      } else {
        DenseForward(shape.Layer(l), theta + shape.ParamOffset(l),
                     ws->y[l - 1].middleRows(r0, r1 - r0), out);
      }
      ActivateInPlace(l + 1 == L ? shape.output : shape.hidden, out);
    }
  });
  return ws->y.back();
}

void MlpBackward(const MlpShape& shape, const float* theta, const ConstMatrixRef& X,
                 const ConstMatrixRef& d_out, MlpWorkspace* ws, float* grad, MatrixRef* dX,
                 int dx_first_col) {
  const int L = shape.NumLayers();
  const int B = static_cast<int>(X.rows());
  // Deltas, block by block: dz_{L-1} = d_out .* f_out'; dz_{l-1} = (dz_l W_l^T) .* f'(y_{l-1}).
  ForEachBlock(B, kRowBlock, [&](int r0, int r1) {
    const int n = r1 - r0;
    auto top = ws->dz[L - 1].middleRows(r0, n);
    top = d_out.middleRows(r0, n);
    ActivationBackwardInPlace(shape.output, ws->y[L - 1].middleRows(r0, n), top);
    for (int l = L - 1; l >= 1; --l) {
      auto below = ws->dz[l - 1].middleRows(r0, n);
      DenseBackwardInput(shape.Layer(l), theta + shape.ParamOffset(l), ws->dz[l].middleRows(r0, n),
                         below);
      ActivationBackwardInPlace(shape.hidden, ws->y[l - 1].middleRows(r0, n), below);
    }
    if (dX != nullptr) {
      // dX[:, c:] = dz_0 W_0[c:, :]^T
      const DenseShape s0 = shape.Layer(0);
      dX->middleRows(r0, n).noalias() =
          ws->dz[0].middleRows(r0, n) *
          DenseWeights(s0, theta).bottomRows(s0.in - dx_first_col).transpose();
    }
  });
  // Parameter gradients: per layer one task for the bias and one per chunk of W's rows; task k is
  // found by walking the layers (there are few), so no task list is allocated.
  auto tasks_of_layer = [&](int l) {
    return 1 + (shape.widths[l] + kGradRowChunk - 1) / kGradRowChunk;
  };
  int total = 0;
  for (int l = 0; l < L; ++l) total += tasks_of_layer(l);
  tbb::parallel_for(0, total, [&](int k) {
    int l = 0;
    while (k >= tasks_of_layer(l)) k -= tasks_of_layer(l++);
    const DenseShape s = shape.Layer(l);
    float* g = grad + shape.ParamOffset(l);
    const Matrix& dz = ws->dz[l];
    if (k == 0) {
      Eigen::Map<RowVector>(g + s.in * s.out, s.out) = dz.colwise().sum();
      return;
    }
    const int row0 = (k - 1) * kGradRowChunk;
    const int rows = std::min(kGradRowChunk, s.in - row0);
    MatrixMap dW(g, s.in, s.out);
    if (l == 0) {
      dW.middleRows(row0, rows).noalias() = X.middleCols(row0, rows).transpose() * dz;
    } else {
      dW.middleRows(row0, rows).noalias() = ws->y[l - 1].middleCols(row0, rows).transpose() * dz;
    }
  });
}

}  // namespace springbok::nn
