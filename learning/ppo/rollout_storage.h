// Rollout storage and generalised advantage estimation, after rsl_rl 1.0.2's RolloutStorage.
//
// T steps of N environments are stored time-major: row t*N + e is step t of environment e.
// Observations are stored normalised, as the policy saw them.
#pragma once

#include <cstdint>
#include <vector>

#include "learning/nn/types.h"

namespace springbok::ppo {

struct RolloutStorage {
  int num_steps = 0;  ///< T
  int num_envs = 0;   ///< N
  int step = 0;       ///< steps stored so far in this rollout.

  nn::Matrix obs;         ///< o_t (T*N x O)
  nn::Matrix privileged;  ///< o_priv_t (T*N x P)
  nn::Matrix actions;     ///< a_t (T*N x A)
  nn::Matrix mu;          ///< mean of pi_old(. | s_t) (T*N x A)
  nn::Vector log_std;     ///< log sigma of pi_old (A), state-independent.
  nn::Vector rewards;     ///< r_t, with the time-out bootstrap added (T*N)
  nn::Vector dones;       ///< d_t in {0, 1}: the episode ended at step t (T*N)
  nn::Vector values;      ///< V_old(s_t) (T*N)
  nn::Vector log_probs;   ///< log pi_old(a_t | s_t) (T*N)
  nn::Vector returns;     ///< R_t = A_t + V_t (T*N)
  nn::Vector advantages;  ///< A_t (T*N), normalised by NormalizeAdvantages()

  void Resize(int steps, int envs, int obs_dim, int privileged_dim, int action_dim);
  int size() const { return num_steps * num_envs; }
};

/// Bootstrapping on time-outs as in rsl_rl 1.0.2: an episode cut by the time limit did not end in
/// the task, so its reward gets the discounted value it would have had,
///   r_t <- r_t + gamma * V(s_t) * timeout_t   (for all N environments of one step).
/// (rsl_rl uses V(s_t), the value of the state the action was taken in, as a stand-in for the
/// unobserved V(s_{t+1}); we follow it.)
void BootstrapTimeOuts(float gamma, const nn::ConstVectorRef& values,
                       const std::vector<std::uint8_t>& time_outs, nn::VectorRef rewards);

/// GAE (Schulman et al., 2016, eq. 11-16) per environment, backwards in time, with
/// V(s_T) = last_values (N) and not_done_t = 1 - d_t:
///   delta_t = r_t + gamma * not_done_t * V_{t+1} - V_t
///   A_t     = delta_t + gamma * lambda * not_done_t * A_{t+1}
///   R_t     = A_t + V_t
/// Writes returns and (unnormalised) advantages.
void ComputeReturns(float gamma, float lambda, const nn::ConstVectorRef& last_values,
                    RolloutStorage* storage);

/// advantages <- (A - mean(A)) / (std(A) + 1e-8) over the whole batch, std with Bessel's
/// correction (torch.std), sums in double.
void NormalizeAdvantages(RolloutStorage* storage);

}  // namespace springbok::ppo
