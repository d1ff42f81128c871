#include "tools/optimize_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "design/bayes_opt.h"
#include "design/objective_command.h"
#include "design/test_functions.h"
#include "terrains/atomic_file.h"

namespace springbok::tools {
namespace {

using design::BayesOpt;
using design::BayesOptOptions;

// --bounds lo:hi,lo:hi,... -> (lower, upper).
void ParseBounds(const std::string& text, Eigen::VectorXd* lower, Eigen::VectorXd* upper) {
  std::vector<std::pair<double, double>> box;
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const std::size_t comma = std::min(text.find(',', begin), text.size());
    const std::string item = text.substr(begin, comma - begin);
    begin = comma + 1;
    const std::size_t colon = item.find(':');
    double lo = 0.0, hi = 0.0;
    std::size_t used_lo = 0, used_hi = 0;
    bool ok = colon != std::string::npos;
    if (ok) {
      try {
        lo = std::stod(item.substr(0, colon), &used_lo);
        hi = std::stod(item.substr(colon + 1), &used_hi);
      } catch (const std::exception&) {
        ok = false;
      }
    }
    ok = ok && used_lo == colon && used_hi == item.size() - colon - 1 && std::isfinite(lo) &&
         std::isfinite(hi) && std::isfinite(hi - lo) && lo < hi;
    if (!ok) {
      throw std::invalid_argument(
          "--bounds " + text + ": entry " + std::to_string(box.size() + 1) + " '" + item +
          "' is not lo:hi with finite numbers lo < hi (and a finite width)");
    }
    box.emplace_back(lo, hi);
  }
  lower->resize(box.size());
  upper->resize(box.size());
  for (std::size_t i = 0; i < box.size(); ++i)
    (*lower)[i] = box[i].first, (*upper)[i] = box[i].second;
}

std::string FormatDesign(const Eigen::VectorXd& x) {
  std::string s;
  char buf[32];
  for (int i = 0; i < x.size(); ++i) {
    std::snprintf(buf, sizeof(buf), "%s%.5g", i ? ", " : "", x[i]);
    s += buf;
  }
  return "[" + s + "]";
}

// The trace: one row per evaluation, written atomically (terrains/atomic_file.h).
void WriteTrace(const std::string& path, const BayesOpt& bo, const design::Constraint& constraint) {
  std::ofstream out = terrains::OpenAtomic(path);
  char buf[64];
  out << "evaluation";
  for (int i = 0; i < bo.dim(); ++i) out << ",x" << i + 1;
  out << ",value,std,feasible,best_value\n";
  const auto number = [&](double v) {
    std::snprintf(buf, sizeof(buf), ",%.17g", v);
    out << buf;
  };
  double best = std::numeric_limits<double>::infinity();
  int row = 0;
  for (const design::Observation& o : bo.observations()) {
    const bool feasible = !constraint || constraint(o.x) >= 0.0;
    if (feasible) best = std::min(best, o.y);
    out << ++row;
    for (int i = 0; i < o.x.size(); ++i) number(o.x[i]);
    number(o.y);
    number(std::sqrt(o.noise_var));
    out << "," << (feasible ? 1 : 0);
    number(best);
    out << "\n";
  }
  terrains::CommitAtomic(&out, path);
}

}  // namespace

CLI::App* AddOptimizeCommand(CLI::App& app) {
  const OptimizeConfig d;
  CLI::App* cmd = app.add_subcommand(
      "optimize", "Bayesian optimisation of a built-in test function or an external program");
  std::string names;
  for (const std::string& n : design::TestFunctionNames()) names += (names.empty() ? "" : ", ") + n;
  CLI::Option* function = cmd->add_option("--function")
                              ->description("built-in test function: " + names)
                              ->default_val(d.function);
  cmd->add_option("--dim")
      ->description("dimension of ackley and rosenbrock")
      ->default_val(d.dim)
      ->check(CLI::Range(1, 100));
  CLI::Option* objective = cmd->add_option(
      "--objective-cmd",
      "external program, run once per evaluation as '<program> x1 ... xd'; its last output "
      "line is a number or {\"value\": v, \"std\": s}");
  CLI::Option* bounds =
      cmd->add_option("--bounds")->description("box of the external program: lo:hi,lo:hi,...");
  objective->needs(bounds);
  bounds->needs(objective);
  function->excludes(objective);
  cmd->add_option("--evaluations")
      ->description("total number of evaluations")
      ->default_val(d.evaluations)
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--initial")
      ->description("Sobol designs before BO (0: max(5, 2 d))")
      ->default_val(d.initial)
      ->check(CLI::Range(0, 100000));
  cmd->add_option("--batch")
      ->description("suggestions per round")
      ->default_val(d.batch)
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--acquisition")
      ->description("logei or ucb")
      ->default_val(d.acquisition)
      ->check(CLI::IsMember({"logei", "ucb"}));
  cmd->add_option("--seed")
      ->description("random seed")
      ->check(CLI::NonNegativeNumber)
      ->default_val(d.seed);
  cmd->add_option("--out")->description("trace CSV")->default_val(d.out);
  cmd->add_option("--state")->description(
      "state file to resume from and save to after every evaluation");
  return cmd;
}

OptimizeConfig ReadOptimizeConfig(const CLI::App& cmd) {
  OptimizeConfig c;
  c.function = cmd.get_option("--function")->as<std::string>();
  c.dim = cmd.get_option("--dim")->as<int>();
  if (cmd.get_option("--objective-cmd")->count()) {
    c.objective_cmd = cmd.get_option("--objective-cmd")->as<std::string>();
    c.bounds = cmd.get_option("--bounds")->as<std::string>();
  }
  c.evaluations = cmd.get_option("--evaluations")->as<int>();
  c.initial = cmd.get_option("--initial")->as<int>();
  c.batch = cmd.get_option("--batch")->as<int>();
  c.acquisition = cmd.get_option("--acquisition")->as<std::string>();
  c.seed = cmd.get_option("--seed")->as<std::uint64_t>();
  c.out = cmd.get_option("--out")->as<std::string>();
  if (cmd.get_option("--state")->count()) c.state = cmd.get_option("--state")->as<std::string>();
  if (!c.state.empty() &&
      std::filesystem::weakly_canonical(c.state) == std::filesystem::weakly_canonical(c.out)) {
    throw std::invalid_argument("optimize: --state and --out are both '" + c.out +
                                "'; the state would overwrite the trace");
  }
  return c;
}

int RunOptimize(const OptimizeConfig& c) {
  // The problem: a built-in test function or the external program.
  const bool external = !c.objective_cmd.empty();
  design::TestFunction problem;
  BayesOptOptions options;
  if (external) {
    ParseBounds(c.bounds, &options.lower, &options.upper);
  } else {
    problem = design::MakeTestFunction(c.function, c.dim);
    options.lower = problem.lower;
    options.upper = problem.upper;
    options.constraint = problem.constraint;
  }
  options.seed = c.seed;
  options.num_initial = c.initial;
  options.acquisition =
      c.acquisition == "ucb" ? design::AcquisitionKind::kUcb : design::AcquisitionKind::kLogEi;

  std::printf("springbok optimize: %s, %d dimensions, %d evaluations, seed %llu, %s, batch %d\n",
              external ? ("`" + c.objective_cmd + "`").c_str() : problem.name.c_str(),
              static_cast<int>(options.lower.size()), c.evaluations,
              static_cast<unsigned long long>(c.seed), c.acquisition.c_str(), c.batch);
  std::printf("  box %s .. %s, trace -> %s%s%s\n", FormatDesign(options.lower).c_str(),
              FormatDesign(options.upper).c_str(), c.out.c_str(),
              c.state.empty() ? "" : ", state -> ", c.state.c_str());

  const bool resume = !c.state.empty() && std::filesystem::exists(c.state);
  BayesOpt bo = resume ? BayesOpt::Load(c.state, options) : BayesOpt(options);
  if (resume) {
    std::printf("  resuming from %s after %zu evaluations\n", c.state.c_str(),
                bo.observations().size());
  }
  std::fflush(stdout);

  double best = std::numeric_limits<double>::infinity();
  for (const design::Observation& o : bo.observations()) {
    if (!options.constraint || options.constraint(o.x) >= 0.0) best = std::min(best, o.y);
  }
  const auto start = std::chrono::steady_clock::now();
  const int first = static_cast<int>(bo.observations().size());
  while (static_cast<int>(bo.observations().size()) < c.evaluations) {
    const int remaining = c.evaluations - static_cast<int>(bo.observations().size());
    for (const Eigen::VectorXd& x : bo.Ask(std::min(c.batch, remaining))) {
      double value = 0.0, sd = 0.0;
      if (external) {
        const design::ObjectiveReading r = design::RunObjectiveCommand(c.objective_cmd, x);
        value = r.value, sd = r.std;
      } else {
        value = problem.f(x);
      }
      bo.Tell(x, value, sd * sd);
      best = std::min(best, value);
      WriteTrace(c.out, bo, options.constraint);
      if (!c.state.empty()) bo.Save(c.state);
      const int done = static_cast<int>(bo.observations().size());
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double eta = elapsed / (done - first) * (c.evaluations - done);
      std::printf("[%4d/%d] %-5s value %12.6g  best %12.6g  x %s  (%.1f s, ETA %.1f s)\n", done,
                  c.evaluations, done <= bo.options().num_initial ? "sobol" : "bo", value, best,
                  FormatDesign(x).c_str(), elapsed, eta);
      std::fflush(stdout);
    }
  }

  const design::Recommendation rec = bo.Recommend();
  std::printf("recommended design %s: observed %.8g, posterior mean %.8g (evaluation %d)\n",
              FormatDesign(rec.x).c_str(), rec.y, rec.mean, rec.index + 1);
  if (!external) {
    std::printf("true value %.8g, regret %.3g against f* = %.8g\n", problem.f(rec.x),
                problem.f(rec.x) - problem.f_star, problem.f_star);
  }
  return 0;
}

}  // namespace springbok::tools
