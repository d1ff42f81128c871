// springbok: the command-line front door. Subcommands grow with the project; today:
//   springbok bench   physics throughput of the built-in ANYmal C (the default main job)
//   springbok info    what the built-in robot model contains
//   springbok terrain write a generated terrain as a greyscale image (PGM) and a mesh (OBJ)
#include <oneapi/tbb/info.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "robots/anymal_c.h"
#include "terrains/export.h"
#include "terrains/generators.h"
#include "tools/throughput.h"

namespace springbok::tools {
namespace {

// A terrain given as "type" or "type:difficulty" on the command line.
struct TerrainSpec {
  terrains::TerrainType type;
  double difficulty;
};

TerrainSpec ParseTerrainSpec(const std::string& text) {
  const std::size_t colon = text.find(':');
  TerrainSpec spec{terrains::ParseTerrainType(text.substr(0, colon)), 1.0};
  if (colon != std::string::npos) {
    const std::string value = text.substr(colon + 1);
    std::size_t used = 0;
    try {
      spec.difficulty = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != value.size() || !(spec.difficulty >= 0.0 && spec.difficulty <= 1.0)) {
      throw std::invalid_argument("--terrain " + text + ": difficulty '" + value +
                                  "' is not a number in [0, 1]");
    }
  }
  return spec;
}

int RunBench(const ThroughputConfig& config, const std::vector<std::string>& terrain_specs,
             const std::vector<double>& dts) {
  std::printf(
      "springbok bench: %d robots standing, random PD targets every %.0f ms, reset on a "
      "fall, %.1f s per case, seed %llu\n",
      config.robots, 1e3 * config.target_period, config.seconds,
      static_cast<unsigned long long>(config.seed));
  std::printf("%-18s %8s %8s %14s %14s %18s %8s\n", "terrain", "dt", "threads", "steps", "steps/s",
              "steps/s/thread", "resets");
  for (const std::string& text : terrain_specs) {
    const TerrainSpec spec = ParseTerrainSpec(text);
    terrains::GeneratorParams params;
    params.difficulty = spec.difficulty;
    params.seed = config.seed;
    const terrains::Heightfield terrain = terrains::Generate(spec.type, params);
    for (double dt : dts) {
      engine::Model model = robots::AnymalC();
      model.options.dt = dt;
      engine::Validate(model);
      for (const ThroughputResult& r : MeasureThroughput(model, terrain, config)) {
        std::printf("%-18s %8.4f %8d %14lld %14.0f %18.0f %8lld\n", text.c_str(), dt, r.threads,
                    static_cast<long long>(r.steps), r.steps_per_second,
                    r.steps_per_second_per_thread, static_cast<long long>(r.resets));
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

int RunInfo() {
  const engine::Model model = robots::AnymalC();
  std::printf("%s: %d bodies, %d joints, total mass %.4f kg, foot radius %.3f m\n",
              model.name.c_str(), engine::kNumBodies, engine::kNumJoints, model.TotalMass(),
              model.foot_radius);
  std::printf("%-8s %9s %9s %9s %9s %9s\n", "joint", "lower", "upper", "torque", "velocity",
              "stand");
  for (int j = 0; j < engine::kNumJoints; ++j) {
    std::printf("%-8s %9.3f %9.3f %9.1f %9.2f %9.2f\n", model.joint_names[j].c_str(),
                model.q_lower[j], model.q_upper[j], model.torque_limit[j], model.velocity_limit[j],
                model.q_stand[j]);
  }
  return 0;
}

struct TerrainOptions {
  std::string type = "rough";
  terrains::GeneratorParams params;
  std::string out = "terrain";  // writes <out>.pgm and <out>.obj
};

int RunTerrain(const TerrainOptions& options) {
  const terrains::TerrainType type = terrains::ParseTerrainType(options.type);
  const terrains::Heightfield hf = terrains::Generate(type, options.params);
  const std::string pgm = options.out + ".pgm";
  const std::string obj = options.out + ".obj";
  terrains::WritePgm(hf, pgm);
  terrains::WriteObj(hf, obj);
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
  CLI::App* bench_cmd = app.add_subcommand("bench", "physics throughput of the built-in robot");
  bench_cmd->add_option("--robots", bench.robots, "robots stepped side by side")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  bench_cmd->add_option("--seconds", bench.seconds, "wall-clock seconds per thread count")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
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
  bench_cmd->add_option("--seed", bench.seed, "random seed")->capture_default_str();

  CLI::App* info_cmd = app.add_subcommand("info", "describe the built-in robot model");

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
  terrain_cmd->add_option("--seed", terrain.params.seed, "random seed")->capture_default_str();
  terrain_cmd->add_option("--out", terrain.out, "output path without extension")
      ->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  try {
    if (*bench_cmd) return springbok::tools::RunBench(bench, terrain_specs, dts);
    if (*info_cmd) return springbok::tools::RunInfo();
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
