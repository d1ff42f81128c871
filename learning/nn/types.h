// Shared vocabulary of learning/nn: the float32 batch matrix and the fixed-partition parallel loop.
//
// Storage convention (used by every file in nn/ and ppo/): a batch is one row-major float matrix
// with one row per sample, so a sample's features are contiguous and a block of consecutive
// samples, X.middleRows(r, n), is itself a contiguous row-major matrix. A network's parameters are
// one flat float vector theta; each layer reads its weights through a Map into it, and its gradient
// has the same layout, so Adam, clipping and checkpoints see one vector.
#pragma once

#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>

namespace springbok::nn {

/// Batch matrix, one row per sample (B x features), row-major.
using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vector = Eigen::VectorXf;
using RowVector = Eigen::RowVectorXf;
using MatrixMap = Eigen::Map<Matrix>;
using ConstMatrixMap = Eigen::Map<const Matrix>;
/// A block of rows of a batch (a view; also accepts a whole Matrix).
using MatrixRef = Eigen::Ref<Matrix>;
using ConstMatrixRef = Eigen::Ref<const Matrix>;
using VectorRef = Eigen::Ref<Vector>;
using ConstVectorRef = Eigen::Ref<const Vector>;

/// Rows per task of the parallel loops. The partition into blocks depends only on the batch size,
/// never on the number of threads, so results are bitwise identical for any thread count.
inline constexpr int kRowBlock = 512;

/// Calls body(begin, end) for the fixed blocks [k * block, min((k + 1) * block, n)) of [0, n), in
/// parallel with TBB when there is more than one block.
template <typename Body>
void ForEachBlock(int n, int block, const Body& body) {
  const int num_blocks = (n + block - 1) / block;
  if (num_blocks <= 1) {
    if (n > 0) body(0, n);
    return;
  }
  tbb::parallel_for(0, num_blocks, [&](int k) { body(k * block, std::min(n, (k + 1) * block)); });
}

}  // namespace springbok::nn
