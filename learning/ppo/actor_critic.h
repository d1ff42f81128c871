// Asymmetric, design-conditioned actor-critic (DESIGN.md sec. 5):
//
//   latent = encoder(o_priv)                 encoder MLP   (P -> encoder_hidden -> Z)
//   mu     = actor([o, latent])              actor MLP     (O + Z -> actor_hidden -> A)
//   pi(a | o, o_priv) = N(mu, diag(exp(2 log_std)))        log_std state-independent (A)
//   V      = critic([o, o_priv])             critic MLP    (O + P -> critic_hidden -> 1)
//
// o is the proprioceptive observation (O = 133 for the locomotion task), o_priv the privileged one
// (P = 46); the encoder is trained end to end through the actor's loss. Inputs are already
// normalised (the running normalisers are stored here, applied by the runner).
//
// Params: one flat vector theta = [encoder | actor | critic | log_std]; the gradient has the same
// layout, so one Adam and one global norm clip serve all of it, as in rsl_rl.
#pragma once

#include <cstdint>
#include <vector>

#include "learning/nn/layers.h"
#include "learning/nn/mlp.h"
#include "learning/ppo/normalizer.h"

namespace springbok::ppo {

/// Sizes of the actor-critic; defaults are the locomotion teacher's.
struct ActorCriticConfig {
  int obs_dim = 133;        ///< O
  int privileged_dim = 46;  ///< P
  int action_dim = 16;      ///< A
  int latent_dim = 16;      ///< Z, encoder output
  std::vector<int> encoder_hidden = {256, 128};
  std::vector<int> actor_hidden = {256, 128, 64};
  std::vector<int> critic_hidden = {256, 128, 64};
  nn::Activation activation = nn::Activation::kElu;  ///< of every hidden layer; outputs linear.
  float init_noise_std = 1.0f;                       ///< initial sigma of every action.
  bool normalize_observations = true;                ///< apply running normalisers to o and o_priv.

  /// Throws std::invalid_argument naming the key and value of the first bad entry.
  void Validate() const;
};

/// The parameters (weights, log std, normalisers) of one policy; shared read-only by threads.
struct ActorCritic {
  ActorCriticConfig config;
  nn::MlpShape encoder, actor, critic;
  int encoder_offset = 0, actor_offset = 0, critic_offset = 0, log_std_offset = 0;
  int num_params = 0;
  nn::Vector theta;  ///< (num_params)
  RunningNormalizer obs_normalizer, privileged_normalizer;

  const float* encoder_theta() const { return theta.data() + encoder_offset; }
  const float* actor_theta() const { return theta.data() + actor_offset; }
  const float* critic_theta() const { return theta.data() + critic_offset; }
  auto log_std() const { return theta.segment(log_std_offset, config.action_dim); }
};

/// Builds the shapes and initialises theta from seed (PyTorch-default layer init, log_std =
/// log(init_noise_std)), normalisers at zero mean and unit variance. Validates the config.
ActorCritic MakeActorCritic(const ActorCriticConfig& config, std::uint64_t seed);

/// `from` with a wider privileged observation of `privileged_dim` >= from's features, the new ones
/// appended (e.g. the height scan after the 46 base features): their rows of the encoder's and the
/// critic's first weight matrices are zero and their normaliser statistics mean 0, variance 1 (at
/// the old sample count), so the result's actions and values equal `from`'s whatever the new
/// features hold; everything else is copied. Fine-tuning then learns to use them. Throws
/// std::invalid_argument if privileged_dim is smaller.
ActorCritic WidenPrivileged(const ActorCritic& from, int privileged_dim);

/// `from` with a wider latent of `latent_dim` >= from's: the encoder's new outputs (appended after
/// the old ones) start from a fresh initialisation of its last layer, and the actor's first-layer
/// rows that read them are zero, so the result's actions and values equal `from`'s; everything
/// else (the critic, log_std, the normalisers) is copied. Fine-tuning then grows the new
/// channels (the actor's rows get a gradient from the first batch, the encoder's new outputs as
/// soon as those rows are non-zero). For a teacher whose 16 latent values carry the whole height
/// scan. Throws std::invalid_argument if latent_dim is smaller.
ActorCritic WidenLatent(const ActorCritic& from, int latent_dim);

/// Buffers of one forward/backward pass at a fixed batch size.
struct ActorCriticWorkspace {
  nn::MlpWorkspace encoder, actor, critic;
  nn::Matrix actor_in;                               ///< [o | latent] (B x O+Z)
  nn::Matrix critic_in;                              ///< [o | o_priv] (B x O+P)
  nn::Matrix d_latent;                               ///< dL/dlatent (B x Z)
  nn::Matrix obs_normalized, privileged_normalized;  ///< for DeterministicAction()
};

/// mu (B x A) for normalised o (B x O), o_priv (B x P).
const nn::Matrix& ActorForward(const ActorCritic& ac, const nn::ConstMatrixRef& obs,
                               const nn::ConstMatrixRef& privileged, ActorCriticWorkspace* ws);

/// The deployable (deterministic) action mu for raw, unnormalised observations: applies the
/// policy's normalisers (if enabled), then ActorForward.
const nn::Matrix& DeterministicAction(const ActorCritic& ac, const nn::ConstMatrixRef& raw_obs,
                                      const nn::ConstMatrixRef& raw_privileged,
                                      ActorCriticWorkspace* ws);

/// V (B x 1).
const nn::Matrix& CriticForward(const ActorCritic& ac, const nn::ConstMatrixRef& obs,
                                const nn::ConstMatrixRef& privileged, ActorCriticWorkspace* ws);

/// After ActorForward and CriticForward on the same batch: given d_mu = dL/dmu (B x A) and
/// d_value = dL/dV (B x 1), writes the encoder, actor and critic blocks of grad (num_params);
/// the log_std block is left to the caller (it does not depend on the networks).
void ActorCriticBackward(const ActorCritic& ac, const nn::ConstMatrixRef& privileged,
                         const nn::ConstMatrixRef& d_mu, const nn::ConstMatrixRef& d_value,
                         ActorCriticWorkspace* ws, nn::Vector* grad);

}  // namespace springbok::ppo
