// Engine micro-benchmarks: the dynamics algorithms and the contact-free step of ANYmal C.
//
//   build/bench/engine_bench [--benchmark_repetitions=5 --benchmark_report_aggregates_only=true]
//
// Each benchmark runs on a fixed set of random states (cycled, so the branch predictor cannot
// learn one state) and reports allocs_per_iter from a counting global operator new.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "engine/aba.h"
#include "engine/arrow_factor.h"
#include "engine/crba.h"
#include "engine/foot_collision.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"
#include "engine/step.h"
#include "robots/anymal_c.h"
#include "robots/cam_knee.h"
#include "robots/standing.h"
#include "terrains/generators.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/random_state.h"

namespace springbok {
namespace {

using engine::Data;
using engine::Model;

constexpr int kNumStates = 64;

// A model and a ring of prepared random states (forward kinematics done).
class EngineFixture : public benchmark::Fixture {
 public:
  void SetUp(const benchmark::State&) override {
    model_ = robots::AnymalC();
    std::mt19937_64 rng(1);
    states_.clear();
    states_.reserve(kNumStates);
    taus_.clear();
    for (int i = 0; i < kNumStates; ++i) {
      Data d(model_);
      d.q = testing::RandomConfiguration(model_, &rng);
      d.v = testing::RandomVelocity(&rng);
      engine::ForwardKinematics(model_, &d);
      states_.push_back(d);
      taus_.push_back(testing::RandomForce(&rng));
    }
  }

 protected:
  // Reports allocations per iteration (should be 0) next to the timing.
  template <typename Body>
  void Run(benchmark::State& state, Body&& body) {
    const testing::AllocationScope scope;
    int i = 0;
    for (auto _ : state) {
      body(&states_[i], taus_[i]);
      i = (i + 1) % kNumStates;
    }
    state.counters["allocs_per_iter"] =
        benchmark::Counter(static_cast<double>(scope.Count()) / state.iterations());
    state.SetItemsProcessed(state.iterations());
  }

  // Steps the ring of states in the air under PD towards random targets, with or without the
  // paper's cam spring on all knees.
  void StepInTheAir(benchmark::State& state, bool springs) {
    std::mt19937_64 rng(2);
    for (Data& d : states_) {
      d.q = testing::RandomConfiguration(model_, &rng);
      d.v.setZero();
      d.q_target = model_.q_stand + testing::RandomForce(&rng, 0.3).tail<engine::kNumJoints>();
      if (springs) robots::SetCamDesign(robots::CamKneeParams{}, robots::PaperCamDesign(), &d);
    }
    Run(state, [&](Data* d, const engine::VecV&) {
      engine::Step(model_, d);
      benchmark::DoNotOptimize(d->q);
    });
  }

  Model model_;
  std::vector<Data> states_;
  std::vector<engine::VecV> taus_;
};

BENCHMARK_F(EngineFixture, BM_ForwardKinematics)(benchmark::State& state) {
  Run(state, [&](Data* d, const engine::VecV&) {
    engine::ForwardKinematics(model_, d);
    benchmark::DoNotOptimize(d->X_WB);
  });
}

BENCHMARK_F(EngineFixture, BM_Crba)(benchmark::State& state) {
  Run(state, [&](Data* d, const engine::VecV&) {
    engine::MassMatrix(model_, d);
    benchmark::DoNotOptimize(d->M);
  });
}

BENCHMARK_F(EngineFixture, BM_Rnea)(benchmark::State& state) {
  Run(state, [&](Data* d, const engine::VecV& tau) {
    engine::VecV out = engine::Rnea(model_, d, tau);
    benchmark::DoNotOptimize(out);
  });
}

BENCHMARK_F(EngineFixture, BM_Aba)(benchmark::State& state) {
  Run(state, [&](Data* d, const engine::VecV& tau) {
    benchmark::DoNotOptimize(engine::Aba(model_, d, tau));
  });
}

// Factor the arrow-structured mass matrix and solve one right-hand side (the step's pattern).
BENCHMARK_F(EngineFixture, BM_MassMatrixSolve)(benchmark::State& state) {
  for (Data& d : states_) engine::MassMatrix(model_, &d);
  const engine::VecJ diag = engine::VecJ::Constant(0.01);
  Run(state, [&](Data* d, const engine::VecV& tau) {
    engine::FactorMassMatrix(d->M, diag, &d->factor);
    engine::VecV x = engine::SolveMassMatrix(d->factor, tau);
    benchmark::DoNotOptimize(x);
  });
}

// The dense alternative the structured factorisation replaces, for the ratio.
BENCHMARK_F(EngineFixture, BM_MassMatrixSolveDenseCholesky)(benchmark::State& state) {
  for (Data& d : states_) engine::MassMatrix(model_, &d);
  Run(state, [&](Data* d, const engine::VecV& tau) {
    Eigen::LLT<engine::MatV> llt(d->M);
    engine::VecV x = llt.solve(tau);
    benchmark::DoNotOptimize(x);
  });
}

// A whole contact-free step (FK, bias, CRBA, implicit PD, factor, solve, integrate) of a robot in
// the air under PD towards random targets.
BENCHMARK_F(EngineFixture, BM_StepNoContact)(benchmark::State& state) {
  StepInTheAir(state, false);
}

// The same with the paper's cam spring on all four knees (the springs' cost is the ratio).
BENCHMARK_F(EngineFixture, BM_StepNoContactSprings)(benchmark::State& state) {
  StepInTheAir(state, true);
}

// The spring torque of four knees from their tables, as the step evaluates it.
BENCHMARK_F(EngineFixture, BM_KneeSpringTorque)(benchmark::State& state) {
  std::array<engine::JointSpringTable, engine::kNumLegs> springs;
  const robots::CamKneeParams params;
  for (int l = 0; l < engine::kNumLegs; ++l) {
    robots::CamDesign design = robots::PaperCamDesign();
    design.q_bar += 0.05 * l;
    springs[l] = robots::CamKneeTable(params, design).spring();
  }
  const testing::AllocationScope scope;
  double q = 0.4;
  for (auto _ : state) {
    for (int l = 0; l < engine::kNumLegs; ++l) {
      double tau, rate;
      springs[l].TorqueAndRate(q + 0.1 * l, &tau, &rate);
      benchmark::DoNotOptimize(tau);
      benchmark::DoNotOptimize(rate);
    }
    q = q < 2.0 ? q + 0.013 : 0.4;
  }
  state.counters["allocs_per_iter"] =
      benchmark::Counter(static_cast<double>(scope.Count()) / state.iterations());
  state.SetItemsProcessed(state.iterations());
}

// A robot standing still on flat ground: four foot contacts, sticking, warm-started.
class StandingFixture : public benchmark::Fixture {
 public:
  void SetUp(const benchmark::State&) override {
    model_ = robots::AnymalC();
    terrains::GeneratorParams params;
    params.difficulty = difficulty_;
    terrain_ = std::make_unique<terrains::Heightfield>(terrains::Generate(type_, params));
    data_ = std::make_unique<Data>(model_);
    if (springs_) {
      robots::SetCamDesign(robots::CamKneeParams{}, robots::PaperCamDesign(), data_.get());
    }
    robots::PlaceStanding(model_, *terrain_, 4.0, 4.0, data_.get());  // tile centre
    for (int i = 0; i < 400; ++i) engine::Step(model_, *terrain_, data_.get());
    start_ = *data_;
  }

 protected:
  void RunSteps(benchmark::State& state) {
    const testing::AllocationScope scope;
    int i = 0;
    for (auto _ : state) {
      engine::Step(model_, *terrain_, data_.get());
      benchmark::DoNotOptimize(data_->q);
      if (++i == 1000) {  // stay near the settled state
        state.PauseTiming();
        data_->q = start_.q;
        data_->v = start_.v;
        i = 0;
        state.ResumeTiming();
      }
    }
    state.counters["allocs_per_iter"] =
        benchmark::Counter(static_cast<double>(scope.Count()) / state.iterations());
    state.counters["contacts"] = data_->contacts.count;
    state.SetItemsProcessed(state.iterations());
  }

  terrains::TerrainType type_ = terrains::TerrainType::kFlat;
  double difficulty_ = 0.0;
  bool springs_ = false;  // the paper's cam on all knees
  Model model_;
  std::unique_ptr<terrains::Heightfield> terrain_;
  std::unique_ptr<Data> data_;
  Data start_{robots::AnymalC()};
};

BENCHMARK_F(StandingFixture, BM_StepStandingFlat)(benchmark::State& state) { RunSteps(state); }

// The same with the paper's cam spring on all four knees.
class StandingSpringsFixture : public StandingFixture {
 public:
  StandingSpringsFixture() { springs_ = true; }
};
BENCHMARK_F(StandingSpringsFixture, BM_StepStandingFlatSprings)(benchmark::State& state) {
  RunSteps(state);
}

BENCHMARK_F(StandingFixture, BM_CollideFeetFlat)(benchmark::State& state) {
  const testing::AllocationScope scope;
  for (auto _ : state) {
    engine::ContactSet contacts;
    contacts.Clear();
    engine::CollideFeet(model_, *terrain_, *data_, &contacts);
    benchmark::DoNotOptimize(contacts.count);
  }
  state.counters["allocs_per_iter"] =
      benchmark::Counter(static_cast<double>(scope.Count()) / state.iterations());
  state.SetItemsProcessed(state.iterations());
}

// The rough terrain of the throughput benchmark (difficulty 1: +-5 cm per 10 cm vertex).
terrains::Heightfield RoughBenchTerrain() {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = 1;
  return terrains::Generate(terrains::TerrainType::kRough, params);
}

// n points at random over the terrain (at least 1 m inside its edges), each z_lo to z_hi above
// the surface.
std::vector<engine::Vec3> PointsAbove(const terrains::Heightfield& terrain, int n, double z_lo,
                                      double z_hi, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Eigen::Vector2d lo = terrain.origin().array() + 1.0;
  const Eigen::Vector2d hi = terrain.far_corner().array() - 1.0;
  std::uniform_real_distribution<double> ux(lo.x(), hi.x()), uy(lo.y(), hi.y()), uz(z_lo, z_hi);
  std::vector<engine::Vec3> points(n);
  for (engine::Vec3& p : points) {
    p.x() = ux(rng);
    p.y() = uy(rng);
    p.z() = terrain.Height(p.x(), p.y()) + uz(rng);
  }
  return points;
}

// One signed-distance query (NearestTerrainPoint) on the rough bench terrain, at 256 random
// points 0-6 cm above the surface with a 5 cm search radius: what a capsule's sample or a box
// point costs (the capsules of the rough throughput benchmark make about 7 such queries per
// step).
void BM_NearestTerrainPointRough(benchmark::State& state) {
  const terrains::Heightfield terrain = RoughBenchTerrain();
  const std::vector<engine::Vec3> points = PointsAbove(terrain, 256, 0.0, 0.06, 7);
  std::size_t k = 0;
  for (auto _ : state) {
    const engine::TerrainProximity prox = engine::NearestTerrainPoint(terrain, points[k], 0.05);
    benchmark::DoNotOptimize(prox.distance);
    k = (k + 1) % points.size();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_NearestTerrainPointRough);

// The clearance certificate (SegmentClearOfTerrain) on the same terrain for a capsule chunk's
// segment: 4 cm long in a random direction, its middle 2-8 cm above the surface, radius 3 cm
// (a shank's 1.75 cm plus a margin). Counter `certified`: the share of queries it proved clear.
void BM_SegmentClearanceRough(benchmark::State& state) {
  const terrains::Heightfield terrain = RoughBenchTerrain();
  const std::vector<engine::Vec3> middles = PointsAbove(terrain, 256, 0.02, 0.08, 11);
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  constexpr double kRadius = 0.03;
  struct Segment {
    engine::Vec3 a, b;
  };
  std::vector<Segment> segments;
  for (const engine::Vec3& mid : middles) {
    const engine::Vec3 half = 0.02 * engine::Vec3(unit(rng), unit(rng), unit(rng)).normalized();
    segments.push_back({mid - half, mid + half});
  }
  std::size_t k = 0;
  std::int64_t certified = 0;
  for (auto _ : state) {
    const bool clear =
        engine::SegmentClearOfTerrain(terrain, segments[k].a, segments[k].b, kRadius);
    benchmark::DoNotOptimize(clear);
    certified += clear;
    k = (k + 1) % segments.size();
  }
  state.counters["certified"] =
      benchmark::Counter(static_cast<double>(certified) / static_cast<double>(state.iterations()));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SegmentClearanceRough);

}  // namespace
}  // namespace springbok

BENCHMARK_MAIN();
