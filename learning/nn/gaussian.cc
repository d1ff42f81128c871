#include "learning/nn/gaussian.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace springbok::nn {
namespace {

constexpr float kHalfLog2Pi = 0.91893853320467274178f;  // log(2 pi) / 2

// A per-action row on the stack, so that no call allocates.
using ActionRow = Eigen::Array<float, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxActionDim>;

ActionRow Row(const ConstVectorRef& v, float scale) {
  if (v.size() > kMaxActionDim) {
    throw std::invalid_argument("Gaussian head: action dimension " + std::to_string(v.size()) +
                                " exceeds kMaxActionDim = " + std::to_string(kMaxActionDim));
  }
  return (scale * v.transpose().array()).exp();
}

double Uniform53(std::mt19937_64* rng) { return static_cast<double>((*rng)() >> 11) * 0x1.0p-53; }

}  // namespace

void GaussianLogProb(const ConstMatrixRef& mu, const ConstVectorRef& log_std,
                     const ConstMatrixRef& a, VectorRef logp) {
  const ActionRow inv_var = Row(log_std, -2.0f);
  const float norm = log_std.sum() + kHalfLog2Pi * static_cast<float>(log_std.size());
  logp.array() = -0.5f * ((a - mu).array().square().rowwise() * inv_var).rowwise().sum() - norm;
}

void GaussianLogProbBackward(const ConstMatrixRef& mu, const ConstVectorRef& log_std,
                             const ConstMatrixRef& a, const ConstVectorRef& d_logp, MatrixRef d_mu,
                             VectorRef d_log_std) {
  const ActionRow inv_var = Row(log_std, -2.0f);
  d_mu = ((a - mu).array().rowwise() * inv_var).colwise() * d_logp.array();
  // sum_b w_b (diff^2 / sigma^2 - 1) = sum_b d_mu_b .* diff_b - sum_b w_b
  d_log_std += (d_mu.array() * (a - mu).array()).colwise().sum().matrix().transpose();
  d_log_std.array() -= d_logp.sum();
}

float GaussianEntropy(const ConstVectorRef& log_std) {
  return (0.5f + kHalfLog2Pi) * static_cast<float>(log_std.size()) + log_std.sum();
}

void GaussianKl(const ConstMatrixRef& mu_old, const ConstVectorRef& log_std_old,
                const ConstMatrixRef& mu_new, const ConstVectorRef& log_std_new, VectorRef kl) {
  const ActionRow inv_2var_new = 0.5f * Row(log_std_new, -2.0f);
  const float constant = (log_std_new - log_std_old).sum() +
                         (Row(log_std_old, 2.0f) * inv_2var_new).sum() -
                         0.5f * static_cast<float>(log_std_old.size());
  kl.array() =
      ((mu_old - mu_new).array().square().rowwise() * inv_2var_new).rowwise().sum() + constant;
}

void StandardNormal(std::mt19937_64* rng, MatrixRef eps) {
  const Eigen::Index cols = eps.cols();
  const Eigen::Index n = eps.size();
  for (Eigen::Index i = 0; i < n; i += 2) {
    // Box-Muller: u1 in (0, 1], u2 in [0, 1).
    const double u1 = 1.0 - Uniform53(rng);
    const double u2 = Uniform53(rng);
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * std::numbers::pi * u2;
    eps(i / cols, i % cols) = static_cast<float>(radius * std::cos(angle));
    if (i + 1 < n)
      eps((i + 1) / cols, (i + 1) % cols) = static_cast<float>(radius * std::sin(angle));
  }
}

void GaussianSample(const ConstMatrixRef& mu, const ConstVectorRef& log_std, std::mt19937_64* rng,
                    MatrixRef a) {
  StandardNormal(rng, a);
  a.array().rowwise() *= Row(log_std, 1.0f);
  a += mu;
}

}  // namespace springbok::nn
