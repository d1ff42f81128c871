// springbok: the command-line front door. Subcommands grow with the project; today:
//   springbok bench   physics throughput (the default main job)
//   springbok robot   what a robot model contains (built-in ANYmal C or a URDF)
//   springbok mjcf    write a robot (and terrain) as MJCF for MuJoCo
//   springbok terrain write a generated terrain as a greyscale image (PGM) and a mesh (OBJ)
//   springbok optimize Bayesian optimisation of a test function or an external program
//   springbok train   train the design-conditioned teacher with PPO (tools/train_command.h)
//   springbok eval    evaluate a policy on knee designs (tools/eval_command.h)
// Commands that simulate take --robot <file.urdf> (default: the built-in ANYmal C).
#include <oneapi/tbb/info.h>

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "terrains/atomic_file.h"
#include "terrains/export.h"
#include "terrains/generators.h"
#include "tools/eval_command.h"
#include "tools/optimize_command.h"
#include "tools/robot_command.h"
#include "tools/terrain_spec.h"
#include "tools/throughput.h"
#include "tools/train_command.h"

namespace springbok::tools {
namespace {

int RunBench(const ThroughputConfig& config, const std::string& robot,
             const std::vector<std::string>& terrain_specs, const std::vector<double>& dts) {
  const engine::Model base_model = LoadRobot(robot);
  char budget[64];
  if (config.rounds > 0) {
    std::snprintf(budget, sizeof(budget), "%d rounds of 100 steps per robot", config.rounds);
  } else {
    std::snprintf(budget, sizeof(budget), "%.1f s", config.seconds);
  }
  std::printf(
      "springbok bench: %d x %s standing, random PD targets every %.0f ms, reset on a "
      "fall, %s per case, seed %llu\n",
      config.robots, base_model.name.c_str(), 1e3 * config.target_period, budget,
      static_cast<unsigned long long>(config.seed));
  std::printf("%-18s %8s %8s %12s %12s %15s %8s %25s %8s %14s %12s\n", "terrain", "dt", "threads",
              "steps", "steps/s", "steps/s/thread", "rounds", "per thread: median round", "resets",
              "contacts/step", "sweeps/step");
  for (const std::string& text : terrain_specs) {
    const TerrainSpec spec = ParseTerrainSpec(text);
    terrains::GeneratorParams params;
    params.difficulty = spec.difficulty;
    params.seed = config.seed;
    const terrains::Heightfield terrain = terrains::Generate(spec.type, params);
    for (double dt : dts) {
      engine::Model model = base_model;
      model.options.dt = dt;
      engine::Validate(model);
      for (const ThroughputResult& r : MeasureThroughput(model, terrain, config)) {
        char spread[64];
        std::snprintf(spread, sizeof(spread), "%.0f (%.0f-%.0f)", r.median_round_per_thread,
                      r.min_round_per_thread, r.max_round_per_thread);
        std::printf("%-18s %8.4f %8d %12lld %12.0f %15.0f %8d %25s %8lld %14.3f %12.3f\n",
                    text.c_str(), dt, r.threads, static_cast<long long>(r.steps),
                    r.steps_per_second, r.steps_per_second_per_thread, r.rounds, spread,
                    static_cast<long long>(r.resets), r.contacts_per_step, r.sweeps_per_step);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

struct TerrainOptions {
  std::string type = "rough";
  terrains::GeneratorParams params;
  std::string out = "terrain";  // writes <out>.pgm and <out>.obj
};

int RunTerrain(const TerrainOptions& options) {
  if (options.out.empty() || std::filesystem::path(options.out).filename().empty()) {
    throw std::invalid_argument("terrain --out: '" + options.out +
                                "' is not a path without extension (e.g. out/stairs)");
  }
  const terrains::TerrainType type = terrains::ParseTerrainType(options.type);
  const terrains::Heightfield hf = terrains::Generate(type, options.params);
  const std::string pgm = options.out + ".pgm";
  const std::string obj = options.out + ".obj";
  terrains::AtomicFiles files;  // the image and the mesh replaced together
  terrains::WritePgm(hf, files.Open(pgm));
  terrains::WriteObj(hf, files.Open(obj));
  files.Commit();
  std::printf(
      "terrain %s, difficulty %.2f, seed %llu: %d x %d vertices at %.3f m, heights "
      "[%.3f, %.3f] m -> %s, %s\n",
      options.type.c_str(), options.params.difficulty,
      static_cast<unsigned long long>(options.params.seed), hf.nx(), hf.ny(), hf.cell_size(),
      hf.min_height(), hf.max_height(), pgm.c_str(), obj.c_str());
  return 0;
}

}  // namespace
}  // namespace springbok::tools

int main(int argc, char** argv) {
  using springbok::tools::ThroughputConfig;
  CLI::App app{
      "springbok: CPU-only simulation and co-design for quadrupeds with parallel-elastic "
      "knees"};
  app.require_subcommand(1);

  ThroughputConfig bench;
  std::vector<double> dts = {0.005, 0.0025};
  std::vector<std::string> terrain_specs = {"flat", "rough:1.0", "stairs_up:0.5"};
  bench.threads = {1, static_cast<int>(oneapi::tbb::info::default_concurrency())};
  if (bench.threads[1] == 1) bench.threads.pop_back();
  std::string robot;  // URDF path; empty: the built-in ANYmal C
  const char* robot_help = "robot URDF file (default: the built-in ANYmal C)";
  CLI::App* bench_cmd = app.add_subcommand("bench", "physics throughput");
  bench_cmd->add_option("--robot", robot, robot_help)->check(CLI::ExistingFile);
  bench_cmd->add_option("--robots", bench.robots, "robots stepped side by side")
      ->check(CLI::Range(1, 1 << 16))
      ->capture_default_str();
  CLI::Option* seconds_opt =
      bench_cmd->add_option("--seconds", bench.seconds, "wall-clock seconds per thread count")
          ->check(CLI::PositiveNumber)
          ->capture_default_str();
  bench_cmd
      ->add_option("--rounds", bench.rounds,
                   "fixed work instead of --seconds: this many rounds of 100 steps per robot "
                   "per thread count")
      ->check(CLI::Range(1, 1 << 20))
      ->excludes(seconds_opt);
  bench_cmd->add_option("--threads", bench.threads, "thread counts to measure")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  bench_cmd->add_option("--dt", dts, "physics time steps (s)")
      ->check(CLI::Range(1e-5, 0.05))
      ->capture_default_str();
  bench_cmd
      ->add_option("--terrain", terrain_specs,
                   "terrains as type[:difficulty], e.g. flat rough:1.0 stairs_up:0.5")
      ->capture_default_str();
  bench_cmd->add_option("--seed", bench.seed, "random seed")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();

  CLI::App* robot_cmd = app.add_subcommand("robot", "describe a robot model as imported");
  robot_cmd->alias("info");
  robot_cmd->add_option("urdf", robot, "URDF file (default: the built-in ANYmal C)")
      ->check(CLI::ExistingFile);

  std::string mjcf_terrain, mjcf_out = "robot.xml";
  std::uint64_t mjcf_seed = 1;
  CLI::App* mjcf_cmd = app.add_subcommand("mjcf", "write the robot (and a terrain) as MJCF");
  mjcf_cmd->add_option("--robot", robot, robot_help)->check(CLI::ExistingFile);
  mjcf_cmd->add_option("--terrain", mjcf_terrain, "terrain as type[:difficulty] (default: none)");
  mjcf_cmd->add_option("--seed", mjcf_seed, "terrain seed")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  mjcf_cmd->add_option("--out", mjcf_out, "MJCF file to write")->capture_default_str();

  springbok::tools::TerrainOptions terrain;
  CLI::App* terrain_cmd =
      app.add_subcommand("terrain", "write a generated terrain as a PGM image and an OBJ mesh");
  terrain_cmd
      ->add_option("--type", terrain.type,
                   "flat, rough, hills, slope_up, slope_down, stairs_up, stairs_down, "
                   "stepping_stones or obstacles")
      ->capture_default_str();
  terrain_cmd->add_option("--difficulty", terrain.params.difficulty, "in [0, 1]")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  terrain_cmd->add_option("--size", terrain.params.size_x, "tile side (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  terrain_cmd->add_option("--cell", terrain.params.cell_size, "grid spacing (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  terrain_cmd->add_option("--seed", terrain.params.seed, "random seed")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  terrain_cmd->add_option("--out", terrain.out, "output path without extension")
      ->capture_default_str();

  CLI::App* optimize_cmd = springbok::tools::AddOptimizeCommand(app);
  springbok::tools::TrainOptions train;
  CLI::App* train_cmd = springbok::tools::AddTrainCommand(app, &train);
  springbok::tools::EvalOptions eval;
  CLI::App* eval_cmd = springbok::tools::AddEvalCommand(app, &eval);

  CLI11_PARSE(app, argc, argv);
  try {
    if (*bench_cmd) return springbok::tools::RunBench(bench, robot, terrain_specs, dts);
    if (*robot_cmd) return springbok::tools::RunRobot(robot);
    if (*optimize_cmd) return springbok::tools::RunOptimize(*optimize_cmd);
    if (*train_cmd) return springbok::tools::RunTrain(train);
    if (*eval_cmd) return springbok::tools::RunEval(eval);
    if (*mjcf_cmd) {
      return springbok::tools::RunMjcf(robot, mjcf_terrain, mjcf_seed, mjcf_out);
    }
    if (*terrain_cmd) {
      terrain.params.size_y = terrain.params.size_x;
      return springbok::tools::RunTerrain(terrain);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "springbok: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
