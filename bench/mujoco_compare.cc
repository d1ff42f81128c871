// springbok and MuJoCo stepping the same robot side by side, in one run: ANYmal C exported with
// robots::WriteMjcf (so both read the same masses, inertias, joints, PD gains, torque limits and
// time step), standing on the same terrain, tracking the same random PD targets (new targets every
// 0.2 s from one seeded stream per robot), reset to standing after a fall. One thread each; the
// ratio is per core. MuJoCo runs with its defaults (Newton solver, elliptic cone as exported).
//
// Each terrain is measured on kRealisations realisations (seed:0..3): its own tile (rough) and its
// own spawn spots and target streams. One realisation's rate is that of its few falls and
// kneeling spells: on rough ground springbok's went 109k-130k steps/s from seed to seed (the
// nineteenth session), so one seed's ratio could move by +-10 % with a change that altered the
// trajectories and not the step's cost.
//
//   mujoco_compare [--benchmark_repetitions=3 ...]
// prints Google Benchmark's table, then steps/s of both and their ratio per terrain: the median
// over the realisations (and repetitions) of each, and the range of the per-realisation ratios.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/step.h"
#include "robots/anymal_c.h"
#include "robots/mjcf_export.h"
#include "robots/standing.h"
#include "terrains/generators.h"

namespace springbok {
namespace {

constexpr int kRobots = 16;  // robots stepped in turn (a ring, as in an environment batch)
constexpr double kTargetPeriod = 0.2;  // s between new random PD targets
constexpr double kTargetRange = 0.3;   // rad around the standing pose
constexpr int kRealisations = 4;       // seeds per terrain (see the file comment)

terrains::Heightfield MakeTerrain(bool rough, int seed) {
  terrains::GeneratorParams params;
  params.difficulty = rough ? 1.0 : 0.0;
  params.seed = 1 + static_cast<std::uint64_t>(seed);
  return terrains::Generate(rough ? terrains::TerrainType::kRough : terrains::TerrainType::kFlat,
                            params);
}

// Targets and falls, shared by both simulators so that they do the same work.
struct Robot {
  explicit Robot(std::uint64_t seed) : rng(seed) {}
  std::mt19937_64 rng;
  engine::VecJ target;
  int steps_to_target = 0;
};

void NewTargets(const engine::Model& model, Robot* r) {
  std::uniform_real_distribution<double> u(-kTargetRange, kTargetRange);
  for (int j = 0; j < engine::kNumJoints; ++j) r->target[j] = model.q_stand[j] + u(r->rng);
  r->steps_to_target = static_cast<int>(std::lround(kTargetPeriod / model.options.dt));
}

// q = [p_WB, quat wxyz, ...] in both simulators.
bool Fallen(const terrains::Heightfield& terrain, const double* q) {
  const double qx = q[4], qy = q[5];
  const double up_z = 1.0 - 2.0 * (qx * qx + qy * qy);  // R_WB(2, 2): base z axis . world z
  return q[2] - terrain.Height(q[0], q[1]) < 0.25 || up_z < 0.5;
}

// The seed of robot i's target stream in a realisation.
std::uint64_t RobotSeed(int seed, int i) {
  return 1000 + 100 * static_cast<std::uint64_t>(seed) + i;
}

// The standing start state of robot i (a 4 x 4 grid at 0.5 m over the tile's centre, shifted by
// up to +-0.25 m per realisation), as springbok places it.
engine::Data StandingStart(const engine::Model& model, const terrains::Heightfield& terrain, int i,
                           int seed) {
  engine::Data d(model);
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
  std::uniform_real_distribution<double> shift(-0.25, 0.25);
  const double sx = seed == 0 ? 0.0 : shift(rng), sy = seed == 0 ? 0.0 : shift(rng);
  const Eigen::Vector2d c = 0.5 * (terrain.origin() + terrain.far_corner());
  robots::PlaceStanding(model, terrain, c.x() + 0.5 * (i % 4) - 0.75 + sx,
                        c.y() + 0.5 * (i / 4) - 0.75 + sy, &d, 0.01);
  return d;
}

void SpringbokSteps(benchmark::State& state, bool rough) {
  const int seed = static_cast<int>(state.range(0));
  const engine::Model model = robots::AnymalC();
  const terrains::Heightfield terrain = MakeTerrain(rough, seed);
  std::vector<engine::Data> data;
  std::vector<Robot> robots;
  for (int i = 0; i < kRobots; ++i) {
    data.push_back(StandingStart(model, terrain, i, seed));
    robots.emplace_back(RobotSeed(seed, i));
    NewTargets(model, &robots.back());
  }
  std::int64_t resets = 0, sweeps = 0, contacts = 0;
  int i = 0;
  for (auto _ : state) {
    engine::Data& d = data[i];
    Robot& r = robots[i];
    if (--r.steps_to_target <= 0) NewTargets(model, &r);
    d.q_target = r.target;
    engine::Step(model, terrain, &d);
    sweeps += d.solver.iterations;
    contacts += d.contacts.count;
    if (Fallen(terrain, d.q.data())) {
      robots::PlaceStanding(model, terrain, d.q[0], d.q[1], &d, 0.01);
      ++resets;
    }
    i = (i + 1) % kRobots;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["resets"] = static_cast<double>(resets);
  state.counters["sweeps"] = static_cast<double>(sweeps) / state.iterations();  // contact solver
  state.counters["contacts"] = static_cast<double>(contacts) / state.iterations();
}

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};

void MujocoSteps(benchmark::State& state, bool rough) {
  const int seed = static_cast<int>(state.range(0));
  const engine::Model model = robots::AnymalC();
  const terrains::Heightfield terrain = MakeTerrain(rough, seed);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("springbok_mujoco_compare_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string xml = (dir / (rough ? "rough.xml" : "flat.xml")).string();
  robots::WriteMjcf(model, &terrain, xml);
  char error[1000] = "";
  std::unique_ptr<mjModel, MjDeleter> m(mj_loadXML(xml.c_str(), nullptr, error, sizeof(error)));
  std::filesystem::remove_all(dir);
  if (m == nullptr) {
    state.SkipWithError((std::string("MuJoCo cannot load the export: ") + error).c_str());
    return;
  }
  std::vector<std::unique_ptr<mjData, MjDeleter>> data;
  std::vector<Robot> robots;
  auto reset = [&](mjData* d, const engine::Data& start) {
    mj_resetData(m.get(), d);
    for (int k = 0; k < engine::kNq; ++k) d->qpos[k] = start.q[k];
    mj_forward(m.get(), d);
  };
  for (int i = 0; i < kRobots; ++i) {
    data.emplace_back(mj_makeData(m.get()));
    reset(data.back().get(), StandingStart(model, terrain, i, seed));
    robots.emplace_back(RobotSeed(seed, i));
    NewTargets(model, &robots.back());
  }
  std::int64_t resets = 0;
  int i = 0;
  for (auto _ : state) {
    mjData* d = data[i].get();
    Robot& r = robots[i];
    if (--r.steps_to_target <= 0) NewTargets(model, &r);
    for (int j = 0; j < engine::kNumJoints; ++j) d->ctrl[j] = r.target[j];
    mj_step(m.get(), d);
    if (Fallen(terrain, d->qpos)) {
      engine::Data start(model);
      robots::PlaceStanding(model, terrain, d->qpos[0], d->qpos[1], &start, 0.01);
      reset(d, start);
      ++resets;
    }
    i = (i + 1) % kRobots;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["resets"] = static_cast<double>(resets);
}

void BM_SideBySideSpringbokFlat(benchmark::State& state) { SpringbokSteps(state, false); }
void BM_SideBySideMujocoFlat(benchmark::State& state) { MujocoSteps(state, false); }
void BM_SideBySideSpringbokRough(benchmark::State& state) { SpringbokSteps(state, true); }
void BM_SideBySideMujocoRough(benchmark::State& state) { MujocoSteps(state, true); }
// Realisations 0 .. kRealisations - 1, each 1 s.
void Realisations(benchmark::internal::Benchmark* b) {
  b->ArgName("seed")->DenseRange(0, kRealisations - 1)->MinTime(1.0);
}
BENCHMARK(BM_SideBySideSpringbokFlat)->Apply(Realisations);
BENCHMARK(BM_SideBySideMujocoFlat)->Apply(Realisations);
BENCHMARK(BM_SideBySideSpringbokRough)->Apply(Realisations);
BENCHMARK(BM_SideBySideMujocoRough)->Apply(Realisations);

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The console table, plus the steps/s of every run kept per benchmark and realisation for the
// ratio summary (and the median aggregate, which is all that
// --benchmark_report_aggregates_only=true reports).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const auto it = run.counters.find("items_per_second");
      if (it == run.counters.end()) continue;
      const std::string& name = run.run_name.function_name;
      if (run.run_type == Run::RT_Iteration) {
        rates_[name][run.run_name.args].push_back(it->second);
      } else if (run.aggregate_name == "median") {
        medians_[name][run.run_name.args] = it->second;
      }
    }
  }

  // Steps/s of a benchmark per realisation ("seed:k"): the median over its runs, else its
  // reported median; empty if it did not run.
  std::map<std::string, double> PerRealisation(const std::string& name) const {
    std::map<std::string, double> out;
    if (const auto m = medians_.find(name); m != medians_.end()) out = m->second;
    if (const auto r = rates_.find(name); r != rates_.end()) {
      for (const auto& [args, v] : r->second) out[args] = MedianOf(v);
    }
    return out;
  }

 private:
  std::map<std::string, std::map<std::string, std::vector<double>>> rates_;
  std::map<std::string, std::map<std::string, double>> medians_;
};

}  // namespace
}  // namespace springbok

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  springbok::RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  std::printf("\nANYmal C, dt %.4f s, one thread each (%s): physics steps per second\n",
              springbok::robots::AnymalC().options.dt, mj_versionString());
  std::printf("(medians over the realisations both ran; the ratio's range over them)\n");
  std::printf("%-8s %12s %14s %14s %8s %16s\n", "terrain", "realisations", "springbok", "MuJoCo",
              "ratio", "ratio range");
  for (const char* terrain : {"Flat", "Rough"}) {
    const auto ours = reporter.PerRealisation(std::string("BM_SideBySideSpringbok") + terrain);
    const auto theirs = reporter.PerRealisation(std::string("BM_SideBySideMujoco") + terrain);
    std::vector<double> a, b, ratios;
    for (const auto& [args, rate] : ours) {
      const auto t = theirs.find(args);
      if (t == theirs.end() || rate == 0.0 || t->second == 0.0) continue;
      a.push_back(rate);
      b.push_back(t->second);
      ratios.push_back(rate / t->second);
    }
    if (ratios.empty()) continue;
    const double ours_median = springbok::MedianOf(a), theirs_median = springbok::MedianOf(b);
    const auto [lo, hi] = std::minmax_element(ratios.begin(), ratios.end());
    std::printf("%-8s %12zu %14.0f %14.0f %7.1fx %7.1fx - %4.1fx\n", terrain, ratios.size(),
                ours_median, theirs_median, ours_median / theirs_median, *lo, *hi);
  }
  benchmark::Shutdown();
  return 0;
}
