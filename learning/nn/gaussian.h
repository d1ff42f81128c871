// Diagonal Gaussian policy head with a state-independent log standard deviation:
// pi(a | s) = N(a; mu(s), diag(sigma^2)), sigma = exp(log_std), log_std one learned vector (A).
// Batches are (B x A), one row per sample.
#pragma once

#include <random>

#include "learning/nn/types.h"

namespace springbok::nn {

/// Largest action dimension the head supports (its per-action rows live on the stack); larger
/// ones throw std::invalid_argument.
inline constexpr int kMaxActionDim = 256;

/// log pi(a) = -sum_i [ (a_i - mu_i)^2 / (2 sigma_i^2) + log sigma_i + log(2 pi) / 2 ], per row.
/// mu, a (B x A); log_std (A); logp (B), sized by the caller.
void GaussianLogProb(const ConstMatrixRef& mu, const ConstVectorRef& log_std,
                     const ConstMatrixRef& a, VectorRef logp);

/// Backward of L = sum_b w_b log pi(a_b) given w = dL/dlogp (B):
///   dL/dmu_bi = w_b (a_bi - mu_bi) / sigma_i^2                  -> d_mu (B x A, overwritten)
///   dL/dlog_std_i += sum_b w_b ((a_bi - mu_bi)^2 / sigma_i^2 - 1) -> d_log_std (A, accumulated)
void GaussianLogProbBackward(const ConstMatrixRef& mu, const ConstVectorRef& log_std,
                             const ConstMatrixRef& a, const ConstVectorRef& d_logp, MatrixRef d_mu,
                             VectorRef d_log_std);

/// Entropy H = sum_i (1/2 + log(2 pi)/2 + log sigma_i), the same for every state;
/// dH/dlog_std_i = 1.
float GaussianEntropy(const ConstVectorRef& log_std);

/// KL(old || new) per row = sum_i [ log(sigma_new / sigma_old)
///   + (sigma_old^2 + (mu_old - mu_new)^2) / (2 sigma_new^2) - 1/2 ]   (rsl_rl's adaptive-lr KL).
void GaussianKl(const ConstMatrixRef& mu_old, const ConstVectorRef& log_std_old,
                const ConstMatrixRef& mu_new, const ConstVectorRef& log_std_new, VectorRef kl);

/// Fills eps (any shape, row by row) with independent standard normal draws from rng (Box-Muller on
/// 53-bit uniforms, so the stream is the same with any standard library).
void StandardNormal(std::mt19937_64* rng, MatrixRef eps);

/// a = mu + sigma .* eps with eps ~ N(0, I) from rng; a sized like mu by the caller.
void GaussianSample(const ConstMatrixRef& mu, const ConstVectorRef& log_std, std::mt19937_64* rng,
                    MatrixRef a);

}  // namespace springbok::nn
