// `springbok optimize`: Bayesian optimisation (design/bayes_opt.h) of a built-in test function or
// of an external black-box program, with progress on the console, the trace as CSV and a state
// file from which an interrupted run resumes and continues identically.
//
//   springbok optimize --function branin --evaluations 50 --seed 1 --out trace.csv
//   springbok optimize --objective-cmd 'python3 sim.py' --bounds 0:1,-2:2 --state run.state
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

namespace springbok::tools {

/// Everything the optimize subcommand was given, with its defaults.
struct OptimizeConfig {
  std::string function = "branin";  ///< built-in test function (design/test_functions.h).
  int dim = 2;                      ///< dimension of ackley and rosenbrock.
  std::string objective_cmd;        ///< external program; when set, replaces --function.
  std::string bounds;               ///< box of the external program: lo:hi,lo:hi,...
  int evaluations = 50;             ///< total number of evaluations, including the initial design.
  int initial = 0;                  ///< Sobol designs before BO; 0 means max(5, 2 d).
  int batch = 1;                    ///< suggestions per Ask (evaluated one after the other).
  std::string acquisition = "logei";  ///< logei or ucb.
  std::uint64_t seed = 1;
  std::string out = "optimize_trace.csv";  ///< trace CSV, rewritten after every evaluation.
  std::string state;  ///< state file: resumed from if it exists, saved after every evaluation.
};

/// Registers the `optimize` subcommand and its options on app.
CLI::App* AddOptimizeCommand(CLI::App& app);

/// Reads the options of a parsed `optimize` subcommand.
OptimizeConfig ReadOptimizeConfig(const CLI::App& cmd);

/// Runs the optimisation; returns the process exit status. Throws std::exception subclasses with
/// messages naming the bad option, file or command.
int RunOptimize(const OptimizeConfig& config);

/// ReadOptimizeConfig then RunOptimize: the dispatch line of springbok.cc.
inline int RunOptimize(const CLI::App& cmd) { return RunOptimize(ReadOptimizeConfig(cmd)); }

}  // namespace springbok::tools
