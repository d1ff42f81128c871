// `springbok train`: trains the asymmetric, design-conditioned teacher with PPO on a locomotion
// task preset (learning/env), the design sampled over the design space every episode.
//
//   springbok train --task flat --out runs/flat               # built-in defaults
//   springbok train --task rough --config my.yaml --out runs/rough
//   springbok train --out runs/flat --resume                  # continue from the last checkpoint
//   springbok train --task rough --init runs/flat/policy.bin --out runs/rough   # fine-tune
//
// The configuration is one YAML mapping, nested or with dotted keys: every key of the task
// (learning/env/config.h, e.g. `rewards.torque`, `num_envs`) plus the training sections
//   train.iterations            PPO iterations in total
//   policy.*                    ppo::ActorCriticConfig (hidden widths, latent, init_noise_std, ...)
//   ppo.*                       ppo::PpoConfig (learning rate, epochs, minibatches, clip, ...)
//   runner.*                    ppo::RunnerConfig (num_steps_per_env, save_interval, seed)
// `springbok train --list-keys` prints every key with its default. Precedence: task preset <
// training defaults < config file < command-line flags. The resolved configuration is printed and
// saved as <out>/config.yaml (the file --resume reads back); the run writes <out>/progress.csv,
// <out>/model_<it>.ckpt (full state) and <out>/policy.bin (the latest policy, what `eval` reads).
// Ctrl-C stops after the current iteration and writes a checkpoint. At the end, the policy is
// evaluated (the rigid baseline and the first-principles design, 1 m/s forward, --eval-episodes
// each; `springbok eval`) into <out>/eval_*. With --shipped, training is skipped and the teacher
// shipped with the project (policies/, README) is evaluated instead.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "learning/env/config.h"
#include "learning/ppo/actor_critic.h"
#include "learning/ppo/ppo.h"
#include "learning/ppo/runner.h"

namespace springbok::tools {

/// Everything a training run is configured by.
struct TrainConfig {
  env::EnvConfig env;
  ppo::ActorCriticConfig policy;
  ppo::PpoConfig ppo;
  ppo::RunnerConfig runner;
  int iterations = 500;  ///< train.iterations
};

/// The training defaults for a task preset (env::TaskConfig plus the number of environments,
/// iterations and hyperparameters that train it on a 2-core machine).
TrainConfig DefaultTrainConfig(const std::string& task);

/// Applies YAML text to `base` (a `task` key restarts from that task's defaults) and validates
/// everything. Throws env::ConfigError naming `source`, the key and the value.
TrainConfig ParseTrainConfig(const std::string& yaml, const std::string& source,
                             const TrainConfig& base);
TrainConfig LoadTrainConfig(const std::string& path, const TrainConfig& base);

/// Every key with its value, dotted, one per line: re-readable by ParseTrainConfig.
std::string ToYaml(const TrainConfig& config);

/// The training keys (train.*, policy.*, ppo.*, runner.*) with defaults and meaning.
std::vector<env::ConfigFieldInfo> TrainFieldTable();

struct TrainOptions {
  std::string task;  ///< task preset; "" is flat, or with resume the run's own
  std::string config_file;
  std::string out;
  bool resume = false;
  int iterations = 0;   ///< > 0 overrides train.iterations
  int envs = 0;         ///< > 0 overrides num_envs
  int threads = -1;     ///< >= 0 overrides threads
  long long seed = -1;  ///< >= 0 overrides runner.seed
  bool quiet = false;   ///< no per-iteration lines
  bool list_keys = false;
  int eval_episodes =
      100;  ///< after training: episodes per design of the closing evaluation (0: none)
  bool shipped = false;  ///< no training: evaluate the shipped teacher of the task instead
  std::string init;      ///< start from this policy's weights (policy.bin or checkpoint)
  std::string robot;     ///< URDF file; "" keeps the configuration's (the built-in ANYmal C)
};

/// The teacher shipped with the project for a task ("<source>/policies/<task>_teacher.bin"), or
/// "" if there is none.
std::string ShippedTeacher(const std::string& task);

CLI::App* AddTrainCommand(CLI::App& app, TrainOptions* options);

/// Runs (or resumes) training; returns the exit status. Throws on bad input, naming it.
int RunTrain(const TrainOptions& options);

}  // namespace springbok::tools
