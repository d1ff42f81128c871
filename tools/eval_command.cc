#include "tools/eval_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "design/objective.h"
#include "learning/env/observation.h"
#include "learning/ppo/policy_file.h"
#include "robots/anymal_c.h"
#include "robots/cam_knee.h"
#include "terrains/atomic_file.h"
#include "terrains/generators.h"
#include "terrains/random.h"
#include "tools/train_command.h"

namespace springbok::tools {
namespace {

namespace fs = std::filesystem;

std::vector<double> ParseNumbers(const std::string& text, const std::string& what) {
  std::vector<double> v;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    std::size_t used = 0;
    double x = 0.0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    while (used < item.size() && std::isspace(static_cast<unsigned char>(item[used]))) ++used;
    if (used == 0 || used != item.size() || !std::isfinite(x)) {
      throw std::invalid_argument(what + ": '" + item + "' is not a number (in '" + text + "')");
    }
    v.push_back(x);
  }
  return v;
}

robots::CamDesign ParseDesign(const std::string& text, const env::EnvConfig& task,
                              const std::string& where) {
  if (text == "baseline" || text == "rigid") return robots::CamDesign{};
  if (text == "first-principles" || text == "first_principles") {
    const engine::Model model = robots::AnymalC();
    return robots::FirstPrinciplesCamDesign(model, task.cam, model.q_stand);
  }
  const std::vector<double> v = ParseNumbers(text, where);
  if (v.size() != 4) {
    throw std::invalid_argument(where + ": '" + text +
                                "' is not a design qbar,a,b,phi0 (4 numbers), baseline or "
                                "first-principles");
  }
  return robots::CamDesign::FromVector(Eigen::Vector4d(v[0], v[1], v[2], v[3]));
}

// The training configuration of a policy: a policy file's metadata, or for a runner checkpoint
// (which holds none) the config.yaml of its run directory, the file train saved beside it.
// Empty, with *source "none", when there is neither.
std::string TrainingConfiguration(const ppo::LoadedPolicy& loaded, const std::string& policy,
                                  std::string* source) {
  if (!loaded.metadata.empty()) {
    *source = policy;
    return loaded.metadata;
  }
  if (loaded.iteration >= 0) {
    const fs::path run_config = fs::path(policy).parent_path() / "config.yaml";
    std::ifstream in(run_config);
    if (in) {
      std::ostringstream text;
      text << in.rdbuf();
      *source = run_config.string();
      return text.str();
    }
  }
  *source = "none";
  return "";
}

// The task to evaluate on: the policy's training configuration, or another preset with the
// training's policy interface (FTG, action scaling, rates, history delays, observation) kept.
// *origin says which, for the header.
env::EnvConfig EvaluationTask(const ppo::LoadedPolicy& loaded, const EvalOptions& o,
                              std::string* origin) {
  env::EnvConfig trained;
  std::string source;
  const std::string training = TrainingConfiguration(loaded, o.policy, &source);
  const bool have_trained = !training.empty();
  if (have_trained) {
    trained =
        ParseTrainConfig(training, source + " (training configuration)", DefaultTrainConfig("flat"))
            .env;
  }
  env::EnvConfig c;
  if (have_trained && (o.task.empty() || o.task == trained.task)) {
    c = trained;
    *origin = "the training configuration (" + source + ")";
  } else if (o.task.empty()) {
    c = env::TaskConfig("flat");
    *origin = "the flat preset (no training configuration)";
  } else {
    c = env::TaskConfig(o.task);
    *origin = "the " + o.task + " preset" +
              (have_trained ? " with the policy's interface (" + source + ")"
                            : std::string(" (no training configuration)"));
    if (have_trained) {
      c.physics_dt = trained.physics_dt;
      c.substeps = trained.substeps;
      c.ftg = trained.ftg;
      c.action = trained.action;
      c.history = trained.history;
      c.observation = trained.observation;
      c.cam = trained.cam;
      c.design_bounds = trained.design_bounds;
      c.robot = trained.robot;
    }
  }
  // The policy's own input size says whether it observes the height scan (a policy saved before
  // the scan existed has no such key in its metadata, and its task's preset may now turn it on).
  c.observation.height_scan = loaded.policy.config.privileged_dim > env::kPrivilegedDim;
  if (!o.config_file.empty()) {  // a task's keys, or a training configuration (its run's own)
    TrainConfig base = DefaultTrainConfig(c.task);
    base.env = c;
    c = LoadTrainConfig(o.config_file, base).env;
    *origin += ", then " + o.config_file;
    if (!o.task.empty() && c.task != o.task) {
      throw std::invalid_argument("--config " + o.config_file + " sets task '" + c.task +
                                  "' but --task is '" + o.task + "'; drop one");
    }
  }
  if (o.episode_length > 0.0) c.termination.episode_length_s = o.episode_length;
  if (!o.robot.empty()) c.robot = fs::absolute(o.robot).string();
  if (!o.terrain.empty()) {
    try {
      c.curriculum.columns = {terrains::ParseTerrainType(o.terrain)};
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--terrain: ") + e.what());
    }
  }
  if (o.terrain_row >= 0) {
    if (o.terrain_row >= c.curriculum.num_rows) {
      throw std::invalid_argument("--terrain-row: " + std::to_string(o.terrain_row) +
                                  " is not a row of task " + c.task + "'s curriculum (rows 0 to " +
                                  std::to_string(c.curriculum.num_rows - 1) + ")");
    }
    c.curriculum.min_init_row = o.terrain_row;
    c.curriculum.max_init_row = o.terrain_row;
  }
  env::ValidateEnvConfig(c, "command line");
  return c;
}

std::vector<robots::CamDesign> CollectDesigns(const EvalOptions& o, const env::EnvConfig& task) {
  std::vector<robots::CamDesign> designs;
  for (const std::string& d : o.designs) designs.push_back(ParseDesign(d, task, "--design"));
  if (!o.designs_file.empty()) {
    std::ifstream in(o.designs_file);
    if (!in) throw std::invalid_argument("--designs-file: cannot open '" + o.designs_file + "'");
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      const auto hash = line.find('#');
      if (hash != std::string::npos) line.resize(hash);
      line.erase(0, line.find_first_not_of(" \t\r"));
      line.erase(line.find_last_not_of(" \t\r") + 1);
      if (line.empty() || line.rfind("qbar", 0) == 0) continue;  // blank, comment or header
      designs.push_back(ParseDesign(line, task, o.designs_file + ":" + std::to_string(n)));
    }
    if (designs.size() == o.designs.size()) {
      throw std::invalid_argument("--designs-file: no design in '" + o.designs_file + "'");
    }
  }
  // Uniform over the design box, rejected until feasible, from a seeded counter-based stream.
  for (int k = 0, draw = 0; k < o.random_designs; ++k) {
    for (int tries = 0;; ++tries) {
      if (tries > 100000) throw std::runtime_error("--random-designs: no feasible design found");
      Eigen::Vector4d x;
      for (int i = 0; i < 4; ++i) {
        const double u = terrains::ToUnitDouble(
            terrains::HashKeys(static_cast<std::uint64_t>(o.seed), 0x44455349474eULL, draw++));
        x[i] = task.design_bounds.lower[i] +
               u * (task.design_bounds.upper[i] - task.design_bounds.lower[i]);
      }
      const robots::CamDesign d = robots::CamDesign::FromVector(x);
      if (robots::IsFeasibleCamDesign(task.cam, d, task.design_bounds)) {
        designs.push_back(d);
        break;
      }
    }
  }
  if (designs.empty()) designs.push_back(robots::CamDesign{});  // the rigid baseline
  return designs;
}

std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", x);
  return buf;
}

std::string JsonNum(double x) { return std::isfinite(x) ? Num(x) : "null"; }

// The three result files of `prefix`, opened (as temporaries) before the evaluation runs.
struct EvalOutputs {
  explicit EvalOutputs(const std::string& prefix)
      : episodes(files.Open(prefix + "_episodes.csv")),
        summary(files.Open(prefix + "_summary.csv")),
        json(files.Open(prefix + "_summary.json")) {}
  terrains::AtomicFiles files;
  std::ofstream& episodes;
  std::ofstream& summary;
  std::ofstream& json;
};

// Writes the results and replaces the three files together.
void WriteOutputs(EvalOutputs* out, const env::EnvConfig& task,
                  const std::vector<design::DesignEvaluation>& results) {
  const auto& names = design::EvaluationMetricNames();
  {
    std::ofstream& f = out->episodes;
    f << "design,qbar,a,b,phi0,episode,terrain";
    for (const auto& n : names) f << ',' << n;
    f << '\n';
    for (std::size_t k = 0; k < results.size(); ++k) {
      const auto& r = results[k];
      for (std::size_t e = 0; e < r.episodes.size(); ++e) {
        f << k << ',' << Num(r.design.q_bar) << ',' << Num(r.design.a) << ',' << Num(r.design.b)
          << ',' << Num(r.design.phi0) << ',' << e << ','
          << terrains::TerrainTypeName(task.curriculum.columns.at(r.terrain_col[e]));
        for (double v : r.episodes[e]) f << ',' << Num(v);
        f << '\n';
      }
    }
  }
  {
    std::ofstream& f = out->summary;
    f << "design,qbar,a,b,phi0,episodes";
    for (const auto& n : names) f << ',' << n << ',' << n << "_se";
    f << '\n';
    for (std::size_t k = 0; k < results.size(); ++k) {
      const auto& r = results[k];
      f << k << ',' << Num(r.design.q_bar) << ',' << Num(r.design.a) << ',' << Num(r.design.b)
        << ',' << Num(r.design.phi0) << ',' << r.episodes.size();
      for (std::size_t m = 0; m < names.size(); ++m) {
        f << ',' << Num(r.mean[m]) << ',' << Num(r.std_error[m]);
      }
      f << '\n';
    }
  }
  {
    std::ofstream& f = out->json;
    f << "{\"designs\": [\n";
    for (std::size_t k = 0; k < results.size(); ++k) {
      const auto& r = results[k];
      f << "  {\"design\": [" << Num(r.design.q_bar) << ", " << Num(r.design.a) << ", "
        << Num(r.design.b) << ", " << Num(r.design.phi0) << "], \"episodes\": " << r.episodes.size()
        << ", \"mean\": {";
      for (std::size_t m = 0; m < names.size(); ++m) {
        f << (m ? ", " : "") << '"' << names[m] << "\": " << JsonNum(r.mean[m]);
      }
      f << "}, \"std_error\": {";
      for (std::size_t m = 0; m < names.size(); ++m) {
        f << (m ? ", " : "") << '"' << names[m] << "\": " << JsonNum(r.std_error[m]);
      }
      f << "}}" << (k + 1 < results.size() ? "," : "") << '\n';
    }
    f << "]}\n";
  }
  out->files.Commit();
}

// Reached and fall rate over all designs' episodes on each terrain column of the task, with
// their binomial standard errors: a task of several columns (the rough preset's stepping stones,
// flat and rough) mixes terrains of very different difficulty in every design's mean.
void PrintByTerrain(const env::EnvConfig& task,
                    const std::vector<design::DesignEvaluation>& results) {
  const int reached = design::EvaluationMetricIndex("reached");
  const int fell = design::EvaluationMetricIndex("fell");
  const std::size_t cols = task.curriculum.columns.size();
  std::vector<double> episodes(cols, 0.0), reached_sum(cols, 0.0), fell_sum(cols, 0.0);
  for (const auto& r : results) {
    for (std::size_t e = 0; e < r.episodes.size(); ++e) {
      const auto c = static_cast<std::size_t>(r.terrain_col[e]);
      episodes[c] += 1.0;
      reached_sum[c] += r.episodes[e][reached];
      fell_sum[c] += r.episodes[e][fell];
    }
  }
  std::printf("by terrain column, all designs:\n");
  for (std::size_t c = 0; c < cols; ++c) {
    if (episodes[c] == 0.0) continue;
    const double p = reached_sum[c] / episodes[c], f = fell_sum[c] / episodes[c];
    std::printf("  %-16s reached %.4f +- %.4f, fall rate %.4f +- %.4f (%.0f episodes)\n",
                std::string(terrains::TerrainTypeName(task.curriculum.columns[c])).c_str(), p,
                std::sqrt(p * (1.0 - p) / episodes[c]), f, std::sqrt(f * (1.0 - f) / episodes[c]),
                episodes[c]);
  }
}

}  // namespace

CLI::App* AddEvalCommand(CLI::App& app, EvalOptions* o) {
  CLI::App* cmd = app.add_subcommand("eval", "evaluate a trained policy on designs");
  cmd->add_option("--policy", o->policy, "policy.bin or a model_<it>.ckpt of a run")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--task", o->task,
                  "task preset (default, or the policy's own task: its training configuration, "
                  "for a checkpoint its run's config.yaml)");
  cmd->add_option("--robot", o->robot, "robot URDF file (default: the policy's training robot)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--config", o->config_file, "YAML overrides of the task")
      ->check(CLI::ExistingFile);
  cmd->add_option("--design", o->designs,
                  "qbar,a,b,phi0 (rad, m, m, rad), baseline or first-principles; repeatable");
  cmd->add_option("--designs-file", o->designs_file, "file with one design per line")
      ->check(CLI::ExistingFile);
  cmd->add_option("--random-designs", o->random_designs, "add this many random feasible designs")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--episodes", o->episodes, "episodes per design")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  cmd->add_option("--command", o->command, "vx,vy,yaw (m/s, m/s, rad/s) or random")
      ->capture_default_str();
  cmd->add_option("--command-period", o->command_period,
                  "with random commands: redraw period (s); 0 keeps the task's")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--episode-length", o->episode_length, "episode length (s); 0 keeps the task's")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--terrain-row", o->terrain_row,
                  "every episode on this curriculum row (0 = easiest; default: the task's "
                  "initial rows)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--terrain", o->terrain,
                  "only this terrain type's column (flat, rough, hills, slope_up, slope_down, "
                  "stairs_up, stairs_down, stepping_stones, obstacles)");
  cmd->add_option("--seed", o->seed, "environment seed")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--threads", o->threads, "threads (0: all)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--out", o->out, "output prefix")->capture_default_str();
  cmd->add_flag("--skip-infeasible", o->skip_infeasible,
                "list and skip designs outside the design space (e.g. a grid) instead of failing");
  return cmd;
}

// Commanded velocities beyond this (m/s, rad/s) are refused: ANYmal walks at ~1 m/s.
constexpr double kMaxCommand = 10.0;

int RunEval(const EvalOptions& o) {
  if (!(o.episode_length >= 0.0 && o.episode_length <= env::kMaxEpisodeLength)) {
    throw std::invalid_argument("--episode-length: " + Num(o.episode_length) + " s is not in [0, " +
                                Num(env::kMaxEpisodeLength) + "] (0 keeps the task's)");
  }
  if (!(o.command_period >= 0.0 && std::isfinite(o.command_period))) {
    throw std::invalid_argument("--command-period: " + Num(o.command_period) +
                                " s is not finite and >= 0");
  }
  if (o.threads < 0 || o.threads > env::kMaxThreads) {
    throw std::invalid_argument("--threads: " + std::to_string(o.threads) + " is not in [0, " +
                                std::to_string(env::kMaxThreads) + "]");
  }
  const ppo::LoadedPolicy loaded = ppo::LoadPolicy(o.policy);
  std::string origin;
  const env::EnvConfig task = EvaluationTask(loaded, o, &origin);
  std::vector<robots::CamDesign> designs = CollectDesigns(o, task);
  if (o.skip_infeasible) {
    std::vector<robots::CamDesign> feasible;
    for (const robots::CamDesign& d : designs) {
      try {
        robots::CheckCamDesign(task.cam, d, task.design_bounds);
        feasible.push_back(d);
      } catch (const std::invalid_argument& e) {
        std::printf("skipped [%g, %g, %g, %g]: %s\n", d.q_bar, d.a, d.b, d.phi0, e.what());
      }
    }
    if (feasible.empty()) throw std::invalid_argument("--skip-infeasible: no feasible design left");
    designs = std::move(feasible);
  }
  design::EvaluationConfig config;
  config.episodes = o.episodes;
  config.seed = static_cast<std::uint64_t>(o.seed);
  config.threads = o.threads;
  config.command_period = o.command_period;
  if (o.command == "random") {
    config.fixed_command = false;
  } else {
    const std::vector<double> c = ParseNumbers(o.command, "--command");
    if (c.size() != 3) {
      throw std::invalid_argument("--command: '" + o.command + "' is not vx,vy,yaw or random");
    }
    for (const double v : c) {
      if (!(std::abs(v) <= kMaxCommand)) {
        throw std::invalid_argument("--command: '" + o.command + "' has a component beyond +-" +
                                    Num(kMaxCommand) + " (m/s, rad/s)");
      }
    }
    config.command = {c[0], c[1], c[2]};
  }
  design::CheckDesigns(task, designs);
  design::CheckPolicyFitsTask(loaded.policy.config, task, o.policy);
  if (o.out.empty() || fs::path(o.out).filename().empty()) {
    throw std::invalid_argument("--out: '" + o.out + "' is not a file prefix (e.g. runs/eval)");
  }
  EvalOutputs outputs(o.out);  // an unwritable location fails here, before the rollouts
  std::printf(
      "springbok eval: %s on task %s (robot %s), %zu designs x %d episodes of %.3g s, command "
      "%s\n",
      o.policy.c_str(), task.task.c_str(), task.robot.c_str(), designs.size(), o.episodes,
      task.termination.episode_length_s, o.command.c_str());
  std::string columns;
  for (const terrains::TerrainType t : task.curriculum.columns) {
    columns += (columns.empty() ? "" : ", ") + std::string(terrains::TerrainTypeName(t));
  }
  std::printf("task configuration: %s\n", origin.c_str());
  std::printf("terrain: rows %d to %d of %d, columns %s\n", task.curriculum.min_init_row,
              std::min(task.curriculum.max_init_row, task.curriculum.num_rows - 1),
              task.curriculum.num_rows, columns.c_str());
  // A row's numbers describe that row only while the robot stays on its tile: from the spawn
  // point (the tile centre, or up to spawn_offset from it) the edge is at least half a tile less
  // the offset away. Up to 1.25 times that, `reached` (80 % of the commanded path) is still
  // decided on the tile.
  const double path = config.fixed_command
                          ? config.command.head<2>().norm() * task.termination.episode_length_s
                          : 0.0;
  const double to_edge = 0.5 * task.curriculum.tile_size - task.randomization.spawn_offset;
  if (o.terrain_row >= 0 && path > 1.25 * to_edge) {
    std::printf(
        "note: the commanded path, %.3g m, is longer than the %.3g m from the spawn point to the "
        "tile's edge: the rest of each episode is on neighbouring tiles (other rows or columns) "
        "or the flat border (--episode-length %.3g keeps it on row %d)\n",
        path, to_edge, 1.25 * to_edge / config.command.head<2>().norm(), o.terrain_row);
  }
  std::printf("%4s %8s %8s %8s %8s | %9s %9s %8s %9s %8s %8s %8s %9s\n", "#", "qbar", "a", "b",
              "phi0", "reward", "cotr", "track", "fwd_err", "v_x", "falls", "reached", "peak_tau");
  const auto start = std::chrono::steady_clock::now();
  const std::vector<design::DesignEvaluation> results = design::EvaluateDesigns(
      loaded.policy, task, designs, config, [](int k, const design::DesignEvaluation& e) {
        std::printf(
            "%4d %8.4f %8.4f %8.4f %8.4f | %9.4g %9.4g %8.4f %9.4f %8.4f %8.3f %8.3f %9.1f\n", k,
            e.design.q_bar, e.design.a, e.design.b, e.design.phi0, e.Mean("return"), e.Mean("cotr"),
            e.Mean("tracking_error"), e.Mean("forward_error"), e.Mean("forward_velocity"),
            e.Mean("fell"), e.Mean("reached"), e.Mean("peak_torque"));
        std::fflush(stdout);
      });
  WriteOutputs(&outputs, task, results);
  double falls = 0.0, err = 0.0, track = 0.0, reached = 0.0;
  for (const auto& r : results) {
    falls += r.Mean("fell");
    err += r.Mean("forward_error");
    track += r.Mean("tracking_error");
    reached += r.Mean("reached");
  }
  const double n = static_cast<double>(results.size());
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (task.curriculum.columns.size() > 1) PrintByTerrain(task, results);
  std::printf(
      "all designs: fall rate %.4f, reached %.4f, forward error %.4f m/s, tracking error %.4f "
      "m/s; %.1f s; wrote %s_episodes.csv, %s_summary.csv, %s_summary.json\n",
      falls / n, reached / n, err / n, track / n, wall, o.out.c_str(), o.out.c_str(),
      o.out.c_str());
  return 0;
}

}  // namespace springbok::tools
