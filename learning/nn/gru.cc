#include "learning/nn/gru.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "learning/nn/layers.h"

namespace springbok::nn {
namespace {

// Sequences per recurrence task: the step-by-step GEMM h_{t-1} W_h is (32 x H) x (H x 3H).
constexpr int kSeqBlock = 32;
// Rows of a weight matrix per gradient task.
constexpr int kGradRowChunk = 32;

struct LayerView {
  int in, H;
  const float* theta;
  ConstMatrixMap Wi() const { return ConstMatrixMap(theta, in, 3 * H); }
  Eigen::Map<const RowVector> bi() const { return {theta + in * 3 * H, 3 * H}; }
  ConstMatrixMap Wh() const { return ConstMatrixMap(theta + (in + 1) * 3 * H, H, 3 * H); }
  Eigen::Map<const RowVector> bh() const { return {theta + (in + 1 + H) * 3 * H, 3 * H}; }
};

LayerView View(const GruShape& s, const float* theta, int l) {
  return {s.LayerInput(l), s.hidden, theta + s.ParamOffset(l)};
}

}  // namespace

int GruShape::ParamOffset(int l) const {
  int offset = 0;
  for (int k = 0; k < l; ++k) offset += LayerParams(k);
  return offset;
}

void GruShape::Validate(const char* key) const {
  if (input < 1 || hidden < 1 || layers < 1) {
    throw std::invalid_argument(std::string(key) + ": GRU sizes must be >= 1, got input " +
                                std::to_string(input) + ", hidden " + std::to_string(hidden) +
                                ", layers " + std::to_string(layers));
  }
}

void GruWorkspace::Resize(const GruShape& shape, int T, int B) {
  steps = T;
  sequences = B;
  const int H = shape.hidden;
  layer.resize(shape.layers);
  for (GruLayerBuffers& b : layer) {
    for (Matrix* m : {&b.xg, &b.hg, &b.gates, &b.dxg, &b.dhg}) m->resize(T * B, 3 * H);
    for (Matrix* m : {&b.h, &b.hprev, &b.dh}) m->resize(T * B, H);
  }
  carry.resize(B, H);
  tmp.resize(B, H);
}

void InitGru(const GruShape& shape, std::mt19937_64* rng, float* theta) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(shape.hidden));
  for (int i = 0; i < shape.NumParams(); ++i) {
    const double u = static_cast<double>((*rng)() >> 11) * 0x1.0p-53;
    theta[i] = static_cast<float>((2.0 * u - 1.0) * bound);
  }
}

const Matrix& GruForward(const GruShape& shape, const float* theta, const ConstMatrixRef& X,
                         const ConstMatrixRef& h0, const ConstMatrixRef& starts, int T,
                         GruWorkspace* ws) {
  const int B = static_cast<int>(X.rows()) / T;
  const int H = shape.hidden;
  ws->Resize(shape, T, B);
  for (int l = 0; l < shape.layers; ++l) {
    const LayerView p = View(shape, theta, l);
    GruLayerBuffers& buf = ws->layer[l];
    const Matrix* below = l == 0 ? nullptr : &ws->layer[l - 1].h;
    // Input projection for all steps at once: xg = X W_i + 1 b_i^T.
    ForEachBlock(T * B, kRowBlock, [&](int r0, int r1) {
      auto xg = buf.xg.middleRows(r0, r1 - r0);
      if (below == nullptr) {
        xg.noalias() = X.middleRows(r0, r1 - r0) * p.Wi();
      } else {
        xg.noalias() = below->middleRows(r0, r1 - r0) * p.Wi();
      }
      xg.rowwise() += p.bi();
    });
    // Recurrence, one block of sequences per task.
    ForEachBlock(B, kSeqBlock, [&](int b0, int b1) {
      const int n = b1 - b0;
      for (int t = 0; t < T; ++t) {
        const int row = t * B + b0;
        auto hp = buf.hprev.middleRows(row, n);
        if (t == 0) {
          hp = h0.middleRows(l * B + b0, n);
        } else {
          hp = buf.h.middleRows(row - B, n);
        }
        for (int i = 0; i < n; ++i) {
          if (starts(t, b0 + i) != 0.0f) hp.row(i).setZero();
        }
        auto hg = buf.hg.middleRows(row, n);
        hg.noalias() = hp * p.Wh();
        hg.rowwise() += p.bh();
        auto g = buf.gates.middleRows(row, n);
        auto xg = buf.xg.middleRows(row, n);
        // r, z = sigmoid(.), n = tanh(xg_n + r .* hg_n)
        g.leftCols(2 * H) =
            (1.0f + (-(xg.leftCols(2 * H) + hg.leftCols(2 * H))).array().exp()).inverse();
        g.rightCols(H) =
            (xg.rightCols(H).array() + g.leftCols(H).array() * hg.rightCols(H).array()).tanh();
        // h = (1 - z) .* n + z .* h_prev = n + z .* (h_prev - n)
        buf.h.middleRows(row, n) =
            g.rightCols(H).array() +
            g.middleCols(H, H).array() * (hp.array() - g.rightCols(H).array());
      }
    });
  }
  return ws->layer.back().h;
}

void GruBackward(const GruShape& shape, const float* theta, const ConstMatrixRef& X,
                 const ConstMatrixRef& starts, const ConstMatrixRef& d_out, GruWorkspace* ws,
                 float* grad, MatrixRef* dX, MatrixRef* dh0) {
  const int T = ws->steps;
  const int B = ws->sequences;
  const int H = shape.hidden;
  ws->layer.back().dh = d_out;
  for (int l = shape.layers - 1; l >= 0; --l) {
    const LayerView p = View(shape, theta, l);
    GruLayerBuffers& buf = ws->layer[l];
    // Through time, one block of sequences per task; carry = dL/dh_{t-1} via the recurrence.
    ForEachBlock(B, kSeqBlock, [&](int b0, int b1) {
      const int n = b1 - b0;
      auto carry = ws->carry.middleRows(b0, n);
      auto dh = ws->tmp.middleRows(b0, n);
      carry.setZero();
      for (int t = T - 1; t >= 0; --t) {
        const int row = t * B + b0;
        dh = buf.dh.middleRows(row, n) + carry;
        const auto g = buf.gates.middleRows(row, n).array();
        const auto r = g.leftCols(H);
        const auto z = g.middleCols(H, H);
        const auto nn = g.rightCols(H);
        const auto hp = buf.hprev.middleRows(row, n).array();
        const auto hgn = buf.hg.middleRows(row, n).rightCols(H).array();
        auto dxg = buf.dxg.middleRows(row, n);
        auto dhg = buf.dhg.middleRows(row, n);
        // d(pre-tanh n) = dh .* (1 - z) .* (1 - n^2)
        dxg.rightCols(H) = dh.array() * (1.0f - z) * (1.0f - nn.square());
        // d(pre-sigmoid z) = dh .* (h_prev - n) .* z (1 - z)
        dxg.middleCols(H, H) = dh.array() * (hp - nn) * z * (1.0f - z);
        // d(pre-sigmoid r) = d(pre-tanh n) .* hg_n .* r (1 - r)
        dxg.leftCols(H) = dxg.rightCols(H).array() * hgn * r * (1.0f - r);
        dhg.leftCols(2 * H) = dxg.leftCols(2 * H);
        dhg.rightCols(H) = dxg.rightCols(H).array() * r;
        // dL/dh_prev = dh .* z + dG_h W_h^T; zero where h_prev was reset.
        carry = dh.array() * z;
        carry.noalias() += dhg * p.Wh().transpose();
        for (int i = 0; i < n; ++i) {
          if (starts(t, b0 + i) != 0.0f) carry.row(i).setZero();
        }
      }
      if (dh0 != nullptr) dh0->middleRows(l * B + b0, n) = carry;
    });
    // Weight gradients over all T*B rows: per matrix one bias task and chunks of its rows.
    const Matrix* below = l == 0 ? nullptr : &ws->layer[l - 1].h;
    float* g = grad + shape.ParamOffset(l);
    const int in = p.in;
    const int chunks_i = (in + kGradRowChunk - 1) / kGradRowChunk;
    const int chunks_h = (H + kGradRowChunk - 1) / kGradRowChunk;
    tbb::parallel_for(0, chunks_i + chunks_h + 2, [&](int k) {
      MatrixMap dWi(g, in, 3 * H);
      Eigen::Map<RowVector> dbi(g + in * 3 * H, 3 * H);
      MatrixMap dWh(g + (in + 1) * 3 * H, H, 3 * H);
      Eigen::Map<RowVector> dbh(g + (in + 1 + H) * 3 * H, 3 * H);
      if (k < chunks_i) {
        const int r0 = k * kGradRowChunk, rows = std::min(kGradRowChunk, in - r0);
        if (below == nullptr) {
          dWi.middleRows(r0, rows).noalias() = X.middleCols(r0, rows).transpose() * buf.dxg;
        } else {
          dWi.middleRows(r0, rows).noalias() = below->middleCols(r0, rows).transpose() * buf.dxg;
        }
      } else if (k < chunks_i + chunks_h) {
        const int r0 = (k - chunks_i) * kGradRowChunk, rows = std::min(kGradRowChunk, H - r0);
        dWh.middleRows(r0, rows).noalias() = buf.hprev.middleCols(r0, rows).transpose() * buf.dhg;
      } else if (k == chunks_i + chunks_h) {
        dbi = buf.dxg.colwise().sum();
      } else {
        dbh = buf.dhg.colwise().sum();
      }
    });
    // Input gradient dG_i W_i^T: to the layer below, or to the caller's dX.
    if (l > 0 || dX != nullptr) {
      ForEachBlock(T * B, kRowBlock, [&](int r0, int r1) {
        auto dxg = buf.dxg.middleRows(r0, r1 - r0);
        if (l > 0) {
          ws->layer[l - 1].dh.middleRows(r0, r1 - r0).noalias() = dxg * p.Wi().transpose();
        } else {
          dX->middleRows(r0, r1 - r0).noalias() = dxg * p.Wi().transpose();
        }
      });
    }
  }
}

}  // namespace springbok::nn
