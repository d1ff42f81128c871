// Evaluating knee designs with a trained design-conditioned policy (DESIGN.md section 6,
// "Objective"): for each design, N episodes of the locomotion task in parallel with the
// deterministic policy (the action mean), every episode run once from its start to its end (fall
// or time-out), and per-episode metrics with their means and standard errors. `springbok eval`,
// the design sweep and the Bayesian-optimisation objective all call this.
//
// The environment is the task's, as configured (randomised friction, masses and pushes included),
// with two changes: every episode gets the evaluated design, and, with a fixed command, every
// episode is commanded that velocity for its whole length. Episode e of a design is the same
// episode (seed, friction, masses, pushes) for every design and every thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "engine/model.h"
#include "learning/env/config.h"
#include "learning/ppo/actor_critic.h"
#include "robots/cam_knee.h"

namespace springbok::design {

struct EvaluationConfig {
  int episodes = 100;         ///< episodes per design (run in parallel).
  std::uint64_t seed = 1;     ///< environment seed.
  bool fixed_command = true;  ///< command `command` throughout; false: the task's random ones.
  engine::Vec3 command{1.0, 0.0, 0.0};  ///< v_x, v_y (m/s, in B), yaw rate (rad/s).
  double command_period = 0.0;  ///< with random commands: redraw period (s); 0 keeps the task's.
  int threads = 0;              ///< stepping threads (0: all).

  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Per-episode metric names: the task's (env::kMetricNames), then
///   forward_velocity   mean over the episode of the base's forward velocity v_B_x (m/s)
///   forward_error      mean over the episode of |c_x - v_B_x| (m/s)
///   progress           straight-line distance from the spawn point to where the episode ended,
///                      over the commanded distance sum |c_xy| dt (1 with a zero command)
///   reached            1 if the episode did not fall and progress >= 0.8 (the rough-terrain
///                      criterion: 80% of the commanded distance without falling)
const std::vector<std::string>& EvaluationMetricNames();
/// Index of metric `name` in EvaluationMetricNames() (std::out_of_range for an unknown name).
int EvaluationMetricIndex(const std::string& name);

struct DesignEvaluation {
  robots::CamDesign design;
  std::vector<std::vector<double>> episodes;  ///< [episode][metric]
  /// Per episode: its tile's column of the task's curriculum (index into curriculum.columns).
  std::vector<int> terrain_col;
  std::vector<double> mean, std_error;  ///< per metric; std_error = sample std / sqrt(N)
  /// Mean of metric `name` (std::out_of_range for an unknown name).
  double Mean(const std::string& name) const;
  double StdError(const std::string& name) const;
};

/// Throws std::invalid_argument naming the first design outside the task's design space (its
/// bounds and constraints) and what it violates.
void CheckDesigns(const env::EnvConfig& task, const std::vector<robots::CamDesign>& designs);

/// Throws std::invalid_argument, naming `policy_name`, if the policy's observation, privileged
/// and action sizes are not the task's (env/observation.h).
void CheckPolicyFitsTask(const ppo::ActorCriticConfig& policy, const env::EnvConfig& task,
                         const std::string& policy_name = "the policy");

/// Called after each design with its index and result (progress output).
using DesignCallback = std::function<void(int index, const DesignEvaluation& result)>;

/// Evaluates each design in turn. Throws std::invalid_argument, before evaluating any, for a
/// design outside the task's design space (naming the design and the violated bound or
/// constraint) and for a policy whose sizes do not match the task's observations.
std::vector<DesignEvaluation> EvaluateDesigns(const ppo::ActorCritic& policy,
                                              const env::EnvConfig& task,
                                              const std::vector<robots::CamDesign>& designs,
                                              const EvaluationConfig& config,
                                              const DesignCallback& on_design = {});

}  // namespace springbok::design
