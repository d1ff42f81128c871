// The on-policy runner (rsl_rl's OnPolicyRunner): collect T steps from N environments with the
// current policy, compute returns, update with PPO, log, checkpoint; repeat.
//
// One iteration:
//   for t in 0..T-1:  mu, V = policy(o_t, o_priv_t); a_t ~ N(mu, sigma); store;
//                     r_t, d_t, o_{t+1} = env.Step(a_t); bootstrap time-outs; normalise o_{t+1}
//   GAE with V(o_T); normalised advantages; PpoUpdate (ppo.h)
// With a log_dir, every checkpoint "model_<it>.ckpt" comes with "policy.bin", the latest policy
// alone (policy_file.h).
//
// All randomness of the learner (initial weights, action noise, minibatch permutations) comes
// from RunnerConfig::seed; the environment gets the same seed in Reset(). Checkpoints hold the
// full state (weights, Adam moments, normalisers, learning rate, iteration, RNG state, current
// observations, episode counters and the environment's own state), so a resumed run continues
// bit for bit like an uninterrupted one.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "learning/ppo/actor_critic.h"
#include "learning/ppo/policy_file.h"
#include "learning/ppo/ppo.h"
#include "learning/ppo/rollout_storage.h"
#include "learning/ppo/vec_env.h"

namespace springbok::ppo {

struct RunnerConfig {
  int num_steps_per_env = 24;  ///< T, steps per environment per iteration (legged_gym's 24).
  std::uint64_t seed = 1;      ///< seeds the learner's RNG and env.Reset().
  std::string log_dir;         ///< "<log_dir>/progress.csv" and "model_<it>.ckpt"; "" = no files.
  int save_interval = 50;      ///< checkpoint every this many iterations (0 = only at the end).
  bool print_progress = true;  ///< one console line per iteration.
  int episode_window = 100;    ///< episodes averaged for mean reward and episode length.
  /// Text stored in "<log_dir>/policy.bin" (policy_file.h), written with every checkpoint.
  std::string policy_metadata;

  /// Throws std::invalid_argument naming the key and value of the first bad entry.
  void Validate() const;
};

/// What one iteration reports, on the console and as one CSV row.
struct IterationLog {
  int iteration = 0;              ///< 1-based count of updates done.
  std::int64_t total_steps = 0;   ///< environment steps (all envs) so far.
  double samples_per_second = 0;  ///< T*N / (collect + update time).
  double collect_seconds = 0, update_seconds = 0;
  double mean_reward = 0;  ///< mean undiscounted episode return over the window (NaN: none).
  double mean_episode_length = 0;  ///< mean episode length over the window, steps (NaN: none).
  PpoUpdateStats update;
  double learning_rate = 0;     ///< after the update.
  double action_std = 0;        ///< mean sigma of the policy.
  double eta_seconds = 0;       ///< remaining time of the current Learn() call.
  std::vector<double> metrics;  ///< per VecEnvSpec::metric_names, mean over this iteration's
                                ///< episodes (NaN if none ended).
};

class Runner {
 public:
  /// Checks the configs against each other and the environment, builds the policy and resets
  /// the environment. Throws std::invalid_argument naming the mismatching key.
  Runner(VecEnv* env, const ActorCriticConfig& ac_config, const PpoConfig& ppo_config,
         const RunnerConfig& config);

  /// Runs num_iterations more iterations. If `stop` becomes true (e.g. from a SIGINT handler),
  /// returns after the current iteration; either way a checkpoint is written at the end (with a
  /// log_dir). Returns the number of iterations run. Throws std::runtime_error, writing
  /// nothing, if an update's losses or weights are not finite; the runner then holds the
  /// diverged state and must not be saved or used further (reload a checkpoint).
  int Learn(int num_iterations, const std::atomic<bool>* stop = nullptr);

  /// Writes the complete state (see above) atomically to `path`.
  void SaveCheckpoint(const std::string& path) const;
  /// Restores a state written by SaveCheckpoint() with the same configuration. On any error
  /// (checkpoint.h, a configuration mismatch naming the key, non-finite weights or optimiser
  /// state, or a progress.csv in log_dir whose columns are not this run's) throws and leaves
  /// this runner and the environment unchanged.
  void LoadCheckpoint(const std::string& path);

  /// Starts from another policy's weights, log std and normalisers (e.g. a flat-ground teacher
  /// to fine-tune on rough terrain), and with `optimizer` (a runner checkpoint's, LoadPolicy)
  /// from its Adam moments and, under the adaptive schedule, its learning rate (clamped to
  /// [min_lr, max_lr]; a fixed schedule keeps ppo.learning_rate). Without one, Adam starts from
  /// zero moments, and the adaptive schedule from min_lr: Adam's first steps move every weight
  /// by about the learning rate whatever its gradient's size, which at the initial 1e-3 undoes a
  /// trained policy (measured on the rough teacher: KL 80-177 in the first iteration, and
  /// stepping-stone success from 53 % to 0 for hundreds of iterations); the schedule then raises
  /// the rate by lr_factor per minibatch while the KL stays below half its target. Throws
  /// std::invalid_argument if the architecture differs from this runner's, naming the field, or
  /// the optimiser's size from the policy's.
  void InitializePolicy(const ActorCritic& policy, const OptimizerState* optimizer = nullptr);

  const ActorCritic& policy() const { return ac_; }
  const nn::AdamState& adam() const { return adam_; }
  float learning_rate() const { return lr_; }
  int iteration() const { return iteration_; }
  const std::vector<IterationLog>& history() const { return history_; }

 private:
  void Observe();
  void Collect(std::vector<double>* metric_sums, std::vector<int>* metric_counts);
  void WriteLog(const IterationLog& log, int remaining);
  void SaveRunFiles() const;  // model_<it>.ckpt and policy.bin

  VecEnv* env_;
  VecEnvSpec spec_;
  PpoConfig ppo_config_;
  RunnerConfig config_;
  ActorCritic ac_;
  nn::AdamState adam_;
  float lr_ = 0.0f;
  int iteration_ = 0;
  std::int64_t total_steps_ = 0;
  std::mt19937_64 rng_;

  VecEnvOutput env_out_;
  nn::Matrix obs_, privileged_;  ///< current normalised observations (N x O), (N x P)
  nn::Matrix actions_;           ///< (N x A)
  nn::Vector log_probs_;         ///< (N)
  RolloutStorage storage_;
  ActorCriticWorkspace act_ws_;
  PpoWorkspace ppo_ws_;

  std::vector<double> episode_return_;  ///< running undiscounted return per env.
  std::vector<int> episode_length_;     ///< running length per env.
  std::deque<double> window_returns_, window_lengths_;
  std::vector<IterationLog> history_;
  std::ofstream csv_;
};

}  // namespace springbok::ppo
