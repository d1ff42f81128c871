// `springbok eval`: rolls out a trained policy (deterministic: the action mean) for N episodes per
// design, in parallel, and writes per-episode and summary metrics (design/objective.h).
//
//   springbok eval --policy runs/flat/policy.bin --task flat --design 0,0,0,0 --episodes 100
//   springbok eval --policy P --design baseline --design first-principles --random-designs 20
//   springbok eval --policy P --designs-file grid.csv --command random --command-period 3
//   springbok eval --policy P --task rough --terrain-row 9 --terrain stepping_stones
//
// Episodes start on the task's curriculum tiles: environment k on column k mod (number of
// columns), on a row drawn in the task's initial range; --terrain-row fixes the row (the paper's
// rough-terrain criterion is measured on the hardest, num_rows - 1) and --terrain keeps one
// terrain type's column.
// Designs are qbar,a,b,phi0 (rad, m, m, rad), or `baseline` (rigid, all zero) or
// `first-principles` (robots::FirstPrinciplesCamDesign); a designs file holds one per line (CSV,
// '#' comments). Writes <out>_episodes.csv (one row per design and episode), <out>_summary.csv and
// <out>_summary.json (mean and standard error of every metric per design), atomically.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace springbok::tools {

struct EvalOptions {
  std::string policy;                ///< policy.bin or a runner checkpoint (required).
  std::string task;                  ///< task preset; default: the policy's training task.
  std::string robot;                 ///< URDF file; default: the policy's training robot.
  std::string config_file;           ///< YAML overrides of the task.
  std::vector<std::string> designs;  ///< qbar,a,b,phi0 | baseline | first-principles
  std::string designs_file;
  int random_designs = 0;  ///< plus this many uniform feasible designs (seeded).
  int episodes = 100;
  std::string command = "1,0,0";  ///< vx,vy,yaw or `random`
  double command_period = 0.0;    ///< with random commands (s); 0 keeps the task's period.
  double episode_length = 0.0;    ///< > 0 overrides termination.episode_length_s (s).
  int terrain_row = -1;           ///< >= 0: every episode on this curriculum row (0 = easiest).
  std::string terrain;            ///< non-empty: only this terrain type's column (e.g. stairs_up).
  long long seed = 1;
  int threads = 0;
  std::string out = "eval";      ///< output prefix
  bool skip_infeasible = false;  ///< list and skip designs outside the space instead of failing
};

CLI::App* AddEvalCommand(CLI::App& app, EvalOptions* options);

/// Runs the evaluation; returns the exit status. Throws on bad input, naming it.
int RunEval(const EvalOptions& options);

}  // namespace springbok::tools
