// Proximal policy optimisation (Schulman et al., 2017) with the semantics of rsl_rl 1.0.2's
// algorithms/ppo.py: clipped surrogate, clipped value loss, entropy bonus, several epochs of
// minibatches over one rollout, Adam with the adaptive-KL learning-rate rule, global grad-norm
// clipping.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "learning/nn/adam.h"
#include "learning/ppo/actor_critic.h"
#include "learning/ppo/rollout_storage.h"

namespace springbok::ppo {

/// PPO hyperparameters; every default is rsl_rl 1.0.2's / legged_gym's (max_action_std: off).
struct PpoConfig {
  float gamma = 0.99f;      ///< discount.
  float lambda = 0.95f;     ///< GAE lambda.
  float clip_param = 0.2f;  ///< epsilon of the ratio (and value) clipping.
  bool use_clipped_value_loss = true;
  float value_loss_coef = 1.0f;  ///< c_1
  float entropy_coef = 0.01f;    ///< c_2
  int num_learning_epochs = 5;
  int num_mini_batches = 4;
  float learning_rate = 1e-3f;  ///< initial Adam learning rate.
  bool adaptive_lr = true;      ///< the adaptive-KL schedule below; false keeps lr fixed.
  float desired_kl = 0.01f;     ///< target KL(pi_old || pi) per minibatch.
  float lr_factor = 1.5f;       ///< lr /= factor if KL > 2 target; lr *= factor if KL < target/2.
  float min_lr = 1e-5f;
  float max_lr = 1e-2f;
  float max_grad_norm = 1.0f;  ///< global L2 norm of the gradient after clipping.
  /// > 0: after every Adam step, each action's sigma is capped at this (projected gradient; not
  /// in rsl_rl), and so is the initial one (CapActionStd). An action whose effect saturates (e.g.
  /// an FTG frequency clamped at its limits) gives the surrogate no gradient on its sigma, and the
  /// entropy bonus alone then grows it without bound. 0 = unbounded (rsl_rl).
  float max_action_std = 0.0f;
  nn::AdamConfig adam;

  /// Throws std::invalid_argument naming the key and value of the first bad entry.
  void Validate() const;
};

/// Rows of one minibatch, gathered from the storage.
struct PpoBatch {
  nn::Matrix obs, privileged, actions, old_mu;                ///< (B x .)
  nn::Vector old_log_std;                                     ///< (A)
  nn::Vector old_log_probs, old_values, advantages, returns;  ///< (B)

  /// Copies rows index[0..B) of the storage (in parallel over fixed blocks).
  void Gather(const RolloutStorage& s, const int* index, int B);
};

/// Loss terms of one minibatch (means over its samples).
struct PpoLossTerms {
  double surrogate = 0.0;  ///< mean max(-A r, -A clip(r, 1 - eps, 1 + eps)), r = pi / pi_old
  double value = 0.0;      ///< mean max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)
  double entropy = 0.0;    ///< mean entropy of pi
  double kl = 0.0;         ///< mean KL(pi_old || pi)
  double total = 0.0;      ///< surrogate + c_1 value - c_2 entropy
};

/// Buffers of PpoLoss and PpoUpdate.
struct PpoWorkspace {
  ActorCriticWorkspace ac;
  PpoBatch batch;
  nn::Vector grad;               ///< dL/dtheta (num_params)
  nn::Vector log_probs, kl;      ///< (B)
  nn::Matrix d_mu, d_value;      ///< (B x A), (B x 1)
  std::vector<int> permutation;  ///< of the T*N samples
};

/// L(theta) on one minibatch and dL/dtheta into ws->grad.
PpoLossTerms PpoLoss(const PpoConfig& config, const ActorCritic& ac, const PpoBatch& batch,
                     PpoWorkspace* ws);

/// Caps each action's sigma of `ac` at config.max_action_std (if > 0). The runner applies it to
/// the policy it starts from as well as after every step: a rollout sampled above the cap, with
/// the first step capping it, measured KL 2.6 (sigma 0.5 capped at 0.35, 16 actions) in that
/// update, which the adaptive schedule answers by dropping the learning rate to min_lr.
void CapActionStd(const PpoConfig& config, ActorCritic* ac);

/// rsl_rl's adaptive-KL rule: lr / factor (>= min_lr) if kl > 2 desired_kl; lr * factor
/// (<= max_lr) if 0 < kl < desired_kl / 2; else lr.
float AdaptLearningRate(const PpoConfig& config, double kl, float lr);

/// Means over all minibatches of one update.
struct PpoUpdateStats {
  double surrogate = 0.0, value = 0.0, entropy = 0.0, kl = 0.0, grad_norm = 0.0;
};

/// One PPO update on a full rollout (returns and normalised advantages computed): one random
/// permutation of the T*N samples (from rng), then num_learning_epochs passes over the same
/// num_mini_batches minibatches. For each minibatch: loss and gradient; with adaptive_lr, the
/// mean KL(pi_old || pi_theta) sets *lr (rsl_rl's rule, applied before the step); the gradient is
/// clipped to max_grad_norm; one Adam step at *lr.
PpoUpdateStats PpoUpdate(const PpoConfig& config, const RolloutStorage& storage, ActorCritic* ac,
                         nn::AdamState* adam, float* lr, std::mt19937_64* rng, PpoWorkspace* ws);

}  // namespace springbok::ppo
