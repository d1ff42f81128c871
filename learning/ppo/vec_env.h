// The vector-environment interface between PPO and a task (the locomotion task of learning/env,
// or the test tasks). N environments are stepped together; every quantity is a batch with one row
// per environment, float32 (learning/nn/types.h).
//
// Contract of an implementation:
//  - Step() applies actions (N x action_dim) to every environment, writes the rewards r_t of that
//    step, and flags environments whose episode ended: done = 1 if it ended for any reason,
//    time_out = 1 (with done = 1) if it ended only because of the time limit, so that PPO can
//    bootstrap from its value. Ended environments are reset inside Step(): obs / privileged are
//    already those of the next episode's first state.
//  - Episodes that ended during a Step() are also listed in `episodes`, with the task's metrics
//    (named by VecEnvSpec::metric_names, one value each) for the console and the CSV log.
//  - Results depend only on the seed and the actions, not on the number of threads.
//  - SaveState()/LoadState() capture everything that determines future outputs (simulator state,
//    RNG streams, episode counters), so that a resumed training run continues bit for bit.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "learning/nn/types.h"

namespace springbok::ppo {

struct VecEnvSpec {
  int num_envs = 0;
  int obs_dim = 0;         ///< proprioceptive observation (133 for the locomotion task).
  int privileged_dim = 0;  ///< privileged observation, critic and encoder only (46).
  int action_dim = 0;      ///< action (16).
  std::vector<std::string> metric_names;  ///< per-episode metrics reported in EpisodeInfo.
};

/// An episode that ended in the last Step().
struct EpisodeInfo {
  int env = 0;                  ///< which environment.
  std::vector<double> metrics;  ///< one value per VecEnvSpec::metric_names.
};

/// Outputs of Reset() and Step(), sized by the caller with Resize() and reused.
struct VecEnvOutput {
  nn::Matrix obs;                       ///< (N x obs_dim)
  nn::Matrix privileged;                ///< (N x privileged_dim)
  nn::Vector rewards;                   ///< (N), r_t of the last step (0 after Reset()).
  std::vector<std::uint8_t> dones;      ///< (N), 1 if the episode ended in the last step.
  std::vector<std::uint8_t> time_outs;  ///< (N), 1 if it ended by the time limit only.
  std::vector<EpisodeInfo> episodes;    ///< episodes that ended in the last step.

  void Resize(const VecEnvSpec& spec) {
    obs.resize(spec.num_envs, spec.obs_dim);
    privileged.resize(spec.num_envs, spec.privileged_dim);
    rewards.setZero(spec.num_envs);
    dones.assign(spec.num_envs, 0);
    time_outs.assign(spec.num_envs, 0);
    episodes.clear();
  }

  /// Clears the per-step results (rewards, dones, time-outs, episodes), keeping the sizes, as
  /// after a Reset().
  void ClearStepResults() {
    rewards.setZero();
    std::fill(dones.begin(), dones.end(), 0);
    std::fill(time_outs.begin(), time_outs.end(), 0);
    episodes.clear();
  }
};

class VecEnv {
 public:
  virtual ~VecEnv() = default;
  virtual const VecEnvSpec& spec() const = 0;
  /// Starts a fresh episode in every environment from `seed`; writes the first observations.
  virtual void Reset(std::uint64_t seed, VecEnvOutput* out) = 0;
  /// One control step of every environment (see the contract above).
  virtual void Step(const nn::Matrix& actions, VecEnvOutput* out) = 0;
  /// Appends the complete state to *bytes.
  virtual void SaveState(std::string* bytes) const = 0;
  /// Restores a state written by SaveState(); throws std::runtime_error if it does not fit.
  virtual void LoadState(const std::string& bytes) = 0;
};

}  // namespace springbok::ppo
