#include "learning/ppo/ppo.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "learning/nn/gaussian.h"

namespace springbok::ppo {
namespace {

void Require(bool ok, const char* key, double value, const char* what) {
  if (!ok) {
    throw std::invalid_argument(std::string("ppo.") + key + ": " + what + ", got " +
                                std::to_string(value));
  }
}

}  // namespace

void PpoConfig::Validate() const {
  Require(gamma >= 0.0f && gamma <= 1.0f, "gamma", gamma, "must be in [0, 1]");
  Require(lambda >= 0.0f && lambda <= 1.0f, "lambda", lambda, "must be in [0, 1]");
  Require(clip_param > 0.0f, "clip_param", clip_param, "must be > 0");
  Require(value_loss_coef >= 0.0f, "value_loss_coef", value_loss_coef, "must be >= 0");
  Require(entropy_coef >= 0.0f, "entropy_coef", entropy_coef, "must be >= 0");
  Require(num_learning_epochs >= 1, "num_learning_epochs", num_learning_epochs, "must be >= 1");
  Require(num_mini_batches >= 1, "num_mini_batches", num_mini_batches, "must be >= 1");
  Require(learning_rate > 0.0f, "learning_rate", learning_rate, "must be > 0");
  Require(desired_kl > 0.0f, "desired_kl", desired_kl, "must be > 0");
  Require(lr_factor > 1.0f, "lr_factor", lr_factor, "must be > 1");
  Require(min_lr > 0.0f && min_lr <= max_lr, "min_lr", min_lr, "must be in (0, max_lr]");
  Require(max_grad_norm > 0.0f, "max_grad_norm", max_grad_norm, "must be > 0");
  Require(max_action_std >= 0.0f, "max_action_std", max_action_std, "must be >= 0 (0: unbounded)");
}

void PpoBatch::Gather(const RolloutStorage& s, const int* index, int B) {
  obs.resize(B, s.obs.cols());
  privileged.resize(B, s.privileged.cols());
  actions.resize(B, s.actions.cols());
  old_mu.resize(B, s.mu.cols());
  old_log_std = s.log_std;
  for (nn::Vector* v : {&old_log_probs, &old_values, &advantages, &returns}) v->resize(B);
  nn::ForEachBlock(B, nn::kRowBlock, [&](int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
      const int i = index[r];
      obs.row(r) = s.obs.row(i);
      privileged.row(r) = s.privileged.row(i);
      actions.row(r) = s.actions.row(i);
      old_mu.row(r) = s.mu.row(i);
      old_log_probs[r] = s.log_probs[i];
      old_values[r] = s.values[i];
      advantages[r] = s.advantages[i];
      returns[r] = s.returns[i];
    }
  });
}

PpoLossTerms PpoLoss(const PpoConfig& c, const ActorCritic& ac, const PpoBatch& batch,
                     PpoWorkspace* ws) {
  const int B = static_cast<int>(batch.obs.rows());
  const int A = ac.config.action_dim;
  const double inv_b = 1.0 / B;
  const nn::Matrix& mu = ActorForward(ac, batch.obs, batch.privileged, &ws->ac);
  const nn::Matrix& value = CriticForward(ac, batch.obs, batch.privileged, &ws->ac);
  const auto log_std = ac.log_std();
  ws->log_probs.resize(B);
  ws->kl.resize(B);
  ws->d_mu.resize(B, A);
  ws->d_value.resize(B, 1);
  nn::GaussianLogProb(mu, log_std, batch.actions, ws->log_probs);
  nn::GaussianKl(batch.old_mu, batch.old_log_std, mu, log_std, ws->kl);

  PpoLossTerms terms;
  const float eps = c.clip_param;
  // Per sample, with r = exp(logp - logp_old): the surrogate term and w = dL/dlogp; the value term
  // and dL/dV. Sums in double in sample order. w goes into ws->log_probs (no longer needed).
  double surrogate = 0.0, value_loss = 0.0, kl = 0.0;
  for (int b = 0; b < B; ++b) {
    const float adv = batch.advantages[b];
    const float ratio = std::exp(ws->log_probs[b] - batch.old_log_probs[b]);
    const float clipped = std::clamp(ratio, 1.0f - eps, 1.0f + eps);
    const float s1 = -adv * ratio, s2 = -adv * clipped;
    surrogate += std::max(s1, s2);
    // The max takes s1 (gradient -A r) unless s2 is larger and the clip is active (gradient 0).
    const bool flat = s2 > s1 && clipped != ratio;
    ws->log_probs[b] = flat ? 0.0f : static_cast<float>(-adv * ratio * inv_b);

    const float v = value(b, 0), ret = batch.returns[b];
    const float l1 = (v - ret) * (v - ret);
    float dv = 2.0f * (v - ret);
    if (c.use_clipped_value_loss) {
      const float old = batch.old_values[b];
      const float delta = v - old;
      const float delta_clipped = std::clamp(delta, -eps, eps);
      const float vc = old + delta_clipped;
      const float l2 = (vc - ret) * (vc - ret);
      value_loss += std::max(l1, l2);
      if (l2 > l1) dv = delta_clipped == delta ? 2.0f * (vc - ret) : 0.0f;
    } else {
      value_loss += l1;
    }
    ws->d_value(b, 0) = static_cast<float>(c.value_loss_coef * dv * inv_b);
    kl += ws->kl[b];
  }
  terms.surrogate = surrogate * inv_b;
  terms.value = value_loss * inv_b;
  terms.entropy = nn::GaussianEntropy(log_std);
  terms.kl = kl * inv_b;
  terms.total = terms.surrogate + c.value_loss_coef * terms.value - c.entropy_coef * terms.entropy;

  // Gradient. log_std: from the log-probabilities and -c_2 dH/dlog_std = -c_2.
  ws->grad.resize(ac.num_params);
  auto d_log_std = ws->grad.segment(ac.log_std_offset, A);
  d_log_std.setConstant(-c.entropy_coef);
  nn::GaussianLogProbBackward(mu, log_std, batch.actions, ws->log_probs, ws->d_mu, d_log_std);
  ActorCriticBackward(ac, batch.privileged, ws->d_mu, ws->d_value, &ws->ac, &ws->grad);
  return terms;
}

void CapActionStd(const PpoConfig& config, ActorCritic* ac) {
  if (!(config.max_action_std > 0.0f)) return;
  auto log_std = ac->theta.segment(ac->log_std_offset, ac->config.action_dim);
  log_std = log_std.cwiseMin(std::log(config.max_action_std));
}

float AdaptLearningRate(const PpoConfig& c, double kl, float lr) {
  if (kl > 2.0 * c.desired_kl) return std::max(c.min_lr, lr / c.lr_factor);
  if (kl < 0.5 * c.desired_kl && kl > 0.0) return std::min(c.max_lr, lr * c.lr_factor);
  return lr;
}

PpoUpdateStats PpoUpdate(const PpoConfig& c, const RolloutStorage& storage, ActorCritic* ac,
                         nn::AdamState* adam, float* lr, std::mt19937_64* rng, PpoWorkspace* ws) {
  const int n = storage.size();
  const int B = n / c.num_mini_batches;
  // One permutation for all epochs (Fisher-Yates), as rsl_rl's mini_batch_generator.
  ws->permutation.resize(n);
  std::iota(ws->permutation.begin(), ws->permutation.end(), 0);
  for (int i = n - 1; i > 0; --i) {
    const int j = static_cast<int>((*rng)() % static_cast<std::uint64_t>(i + 1));
    std::swap(ws->permutation[i], ws->permutation[j]);
  }
  PpoUpdateStats stats;
  for (int epoch = 0; epoch < c.num_learning_epochs; ++epoch) {
    for (int m = 0; m < c.num_mini_batches; ++m) {
      ws->batch.Gather(storage, ws->permutation.data() + m * B, B);
      const PpoLossTerms terms = PpoLoss(c, *ac, ws->batch, ws);
      if (c.adaptive_lr) *lr = AdaptLearningRate(c, terms.kl, *lr);
      stats.grad_norm += nn::ClipGradNorm(c.max_grad_norm, &ws->grad);
      nn::AdamStep(c.adam, *lr, ws->grad, adam, &ac->theta);
      CapActionStd(c, ac);
      stats.surrogate += terms.surrogate;
      stats.value += terms.value;
      stats.entropy += terms.entropy;
      stats.kl += terms.kl;
    }
  }
  const double updates = static_cast<double>(c.num_learning_epochs) * c.num_mini_batches;
  stats.surrogate /= updates;
  stats.value /= updates;
  stats.entropy /= updates;
  stats.kl /= updates;
  stats.grad_norm /= updates;
  return stats;
}

}  // namespace springbok::ppo
