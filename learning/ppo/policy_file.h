// The policy alone (architecture, weights, log std, observation normalisers) as a small
// checkpoint file: what `springbok train` ships and `springbok eval` / export read. A full runner
// checkpoint (runner.h) also holds Adam moments, RNG and environment state; LoadPolicy() reads
// the policy out of either kind, so any checkpoint of a run can be evaluated.
//
// Payload (checkpoint.h framing: magic, version, size, checksum, written atomically):
//   "springbok.ppo.Policy", dims [O, P, A, Z, activation, normalize], encoder/actor/critic
//   hidden widths, init_noise_std, theta, obs and privileged normalisers (mean, var, count),
//   then free-form text metadata (what trained it).
#pragma once

#include <optional>
#include <string>

#include "learning/nn/adam.h"
#include "learning/ppo/actor_critic.h"
#include "learning/ppo/checkpoint.h"

namespace springbok::ppo {

/// Writes `ac` and `metadata` (any text; `springbok train` stores the task and its config) to
/// `path` atomically. Throws std::runtime_error naming the file on I/O failure.
void SavePolicy(const ActorCritic& ac, const std::string& path, const std::string& metadata = "");

/// The optimiser of a training run at a checkpoint: Adam's moments and the learning rate the
/// schedule had reached. A run started from the checkpoint's policy (`train --init`) continues
/// with them (Runner::InitializePolicy).
struct OptimizerState {
  nn::AdamState adam;
  float learning_rate = 0.0f;
};

struct LoadedPolicy {
  ActorCritic policy;
  std::string metadata;  ///< as saved; "" for a runner checkpoint.
  int iteration = -1;    ///< training iteration for a runner checkpoint, else -1.
  std::optional<OptimizerState> optimizer;  ///< a runner checkpoint's; none in a policy file.
};

/// Reads a policy file or a runner checkpoint. Throws std::runtime_error naming the file and the
/// problem: missing, truncated, corrupt (checksum), another kind of checkpoint, inconsistent
/// sizes.
LoadedPolicy LoadPolicy(const std::string& path);

// The field blocks that policy files and runner checkpoints (runner.cc) share.
/// dims [O, P, A, Z, activation, normalize], then the encoder, actor and critic hidden widths.
void WriteArchitecture(const ActorCriticConfig& config, CheckpointWriter* w);
/// Reads what WriteArchitecture() wrote (init_noise_std keeps its default).
ActorCriticConfig ReadArchitecture(CheckpointReader* r);
/// Mean, variance and count of the observation, then the privileged normaliser. Reading fails
/// (naming the file) on a non-finite mean, variance or count, or a negative one.
void WriteNormalizers(const ActorCritic& ac, CheckpointWriter* w);
void ReadNormalizers(CheckpointReader* r, ActorCritic* ac);
/// A runner checkpoint's learning rate, Adam moments and step count, each as written by
/// Runner::SaveCheckpoint (the learning rate before theta, the moments after it). Reading fails
/// (naming the file) on a learning rate that is not finite and positive, non-finite moments, a
/// negative second moment or step count.
float ReadLearningRate(CheckpointReader* r);
nn::AdamState ReadAdamState(CheckpointReader* r, int num_params);
/// Fails (naming r's file) if a parameter of ac is not finite.
void CheckFiniteParameters(const CheckpointReader& r, const ActorCritic& ac);

}  // namespace springbok::ppo
