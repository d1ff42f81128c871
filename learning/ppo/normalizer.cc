#include "learning/ppo/normalizer.h"

#include <cmath>

namespace springbok::ppo {

void RunningNormalizer::Reset(int dim) {
  mean.setZero(dim);
  var.setOnes(dim);
  count = 0.0;
}

void RunningNormalizer::Update(const nn::ConstMatrixRef& X) {
  const double n = static_cast<double>(X.rows());
  if (n == 0) return;
  const Eigen::Index D = X.cols();
  for (Eigen::Index j = 0; j < D; ++j) {
    // Two passes over the column in double, in row order.
    double sum = 0.0;
    for (Eigen::Index i = 0; i < X.rows(); ++i) sum += X(i, j);
    const double batch_mean = sum / n;
    double sq = 0.0;
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      const double d = X(i, j) - batch_mean;
      sq += d * d;
    }
    const double batch_var = sq / n;
    const double total = count + n;
    const double delta = batch_mean - mean[j];
    mean[j] += delta * n / total;
    var[j] = (var[j] * count + batch_var * n + delta * delta * count * n / total) / total;
  }
  count += n;
}

void RunningNormalizer::Apply(const nn::ConstMatrixRef& X, nn::MatrixRef out) const {
  const Eigen::Index D = X.cols();
  for (Eigen::Index j = 0; j < D; ++j) {
    const float m = static_cast<float>(mean[j]);
    const float inv_std = static_cast<float>(1.0 / std::sqrt(var[j] + eps));
    out.col(j) = (X.col(j).array() - m) * inv_std;
  }
}

}  // namespace springbok::ppo
