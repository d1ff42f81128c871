// springbok and MuJoCo stepping the same robot side by side, in one run: ANYmal C exported with
// robots::WriteMjcf (so both read the same masses, inertias, joints, PD gains, torque limits and
// time step), standing on the same terrain, tracking the same random PD targets (new targets every
// 0.2 s from one seeded stream per robot), reset to standing after a fall. One thread each; the
// ratio is per core. MuJoCo runs with its defaults (Newton solver, elliptic cone as exported).
//
//   mujoco_compare [--benchmark_repetitions=5 ...]
// prints Google Benchmark's table, then steps/s of both and their ratio per terrain (medians when
// repeated).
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

terrains::Heightfield MakeTerrain(bool rough) {
  terrains::GeneratorParams params;
  params.difficulty = rough ? 1.0 : 0.0;
  params.seed = 1;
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

// The standing start state of robot i (spread over the tile's centre), as springbok places it.
engine::Data StandingStart(const engine::Model& model, const terrains::Heightfield& terrain,
                           int i) {
  engine::Data d(model);
  const Eigen::Vector2d c = 0.5 * (terrain.origin() + terrain.far_corner());
  robots::PlaceStanding(model, terrain, c.x() + 0.5 * (i % 4) - 0.75, c.y() + 0.5 * (i / 4) - 0.75,
                        &d, 0.01);
  return d;
}

void SpringbokSteps(benchmark::State& state, bool rough) {
  const engine::Model model = robots::AnymalC();
  const terrains::Heightfield terrain = MakeTerrain(rough);
  std::vector<engine::Data> data;
  std::vector<Robot> robots;
  for (int i = 0; i < kRobots; ++i) {
    data.push_back(StandingStart(model, terrain, i));
    robots.emplace_back(1000 + i);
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
  const engine::Model model = robots::AnymalC();
  const terrains::Heightfield terrain = MakeTerrain(rough);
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
    reset(data.back().get(), StandingStart(model, terrain, i));
    robots.emplace_back(1000 + i);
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
BENCHMARK(BM_SideBySideSpringbokFlat)->MinTime(1.0);
BENCHMARK(BM_SideBySideMujocoFlat)->MinTime(1.0);
BENCHMARK(BM_SideBySideSpringbokRough)->MinTime(1.0);
BENCHMARK(BM_SideBySideMujocoRough)->MinTime(1.0);

// The console table, plus the steps/s of every run kept for the ratio summary (and the median
// aggregate, which is all that --benchmark_report_aggregates_only=true reports).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const auto it = run.counters.find("items_per_second");
      if (it == run.counters.end()) continue;
      if (run.run_type == Run::RT_Iteration) {
        rates_[run.run_name.function_name].push_back(it->second);
      } else if (run.aggregate_name == "median") {
        medians_[run.run_name.function_name] = it->second;
      }
    }
  }

  // Median steps/s of a benchmark over its runs, else its reported median (0 if it did not run).
  double Median(const std::string& name) const {
    const auto it = rates_.find(name);
    if (it == rates_.end() || it->second.empty()) {
      const auto m = medians_.find(name);
      return m == medians_.end() ? 0.0 : m->second;
    }
    std::vector<double> v = it->second;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  }

 private:
  std::map<std::string, std::vector<double>> rates_;
  std::map<std::string, double> medians_;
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
  std::printf("%-8s %14s %14s %8s\n", "terrain", "springbok", "MuJoCo", "ratio");
  for (const char* terrain : {"Flat", "Rough"}) {
    const double ours = reporter.Median(std::string("BM_SideBySideSpringbok") + terrain);
    const double theirs = reporter.Median(std::string("BM_SideBySideMujoco") + terrain);
    if (ours == 0.0 || theirs == 0.0) continue;
    std::printf("%-8s %14.0f %14.0f %7.1fx\n", terrain, ours, theirs, ours / theirs);
  }
  benchmark::Shutdown();
  return 0;
}
