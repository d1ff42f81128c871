// Locomotion-environment throughput (learning/env): environment steps per second per core with
// random actions (no policy), on flat and rough terrain, with 1 and 2 threads, and the share of
// the step spent outside physics.
//
//   build/bench/env_bench [--benchmark_filter=...]
//
// BM_EnvStep/<terrain>/<threads>: one iteration is one LocomotionEnv::Step() of kNumEnvs
// environments (4 physics steps each by default). Reported: env_steps_per_s_per_core = env steps
// per wall second / threads; env_steps_per_cpu_s = env steps per second of process CPU time (all
// threads), the per-core rate that other load on the machine does not dilute; allocs_per_iter.
//
// BM_EnvOutsidePhysics/<terrain>: measures the share outside physics on one thread by replay.
// From a saved env state it runs kReplaySteps env steps recording every environment's PD targets
// and push wrench (untimed), reloads the state and times the same env steps, then times
// engine::Step alone on copies of the same robots replaying the recorded inputs, which
// reproduces the same trajectories bit for bit (replay_same_trajectory counts the environments
// whose final state matched exactly). Termination by contact is off
// here and only a robot turned upside down resets: a reset robot would replay as a fallen one,
// whose body contacts cost more physics than the standing robot the env continues with.
// outside_physics_share = 1 - t_physics / t_env, both in thread CPU time (a one-thread arena runs
// its work on the calling thread), so other processes on the machine do not skew it.
#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cstdint>
#include <ctime>
#include <memory>
#include <new>
#include <random>
#include <vector>

#include "engine/step.h"
#include "learning/env/locomotion_env.h"
#include "tests/support/alloc_counter.h"

namespace springbok {
namespace {

constexpr int kNumEnvs = 128;
constexpr int kNumActionSets = 32;
constexpr int kReplaySteps = 100;

env::EnvConfig BenchConfig(bool rough, int threads) {
  env::EnvConfig c = env::TaskConfig(rough ? "rough" : "flat");
  c.num_envs = kNumEnvs;
  c.threads = threads;
  return c;
}

double CpuSeconds(clockid_t clock) {
  timespec ts;
  clock_gettime(clock, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double ProcessCpuSeconds() { return CpuSeconds(CLOCK_PROCESS_CPUTIME_ID); }
double ThreadCpuSeconds() { return CpuSeconds(CLOCK_THREAD_CPUTIME_ID); }

// A copy of an environment's Data at the same address modulo 64 as the original: the engine's
// last bits depend on that alignment (see LocomotionEnv::Slot), and the replay must be exact.
class ReplayData {
 public:
  explicit ReplayData(const engine::Data& source) {
    const std::size_t offset = reinterpret_cast<std::uintptr_t>(&source) % 64;
    buffer_ = static_cast<char*>(::operator new(sizeof(engine::Data) + 64, std::align_val_t(64)));
    data_ = new (buffer_ + offset) engine::Data(source);
  }
  ReplayData(ReplayData&& o) noexcept : buffer_(o.buffer_), data_(o.data_) {
    o.buffer_ = nullptr;
    o.data_ = nullptr;
  }
  ReplayData(const ReplayData&) = delete;
  ReplayData& operator=(const ReplayData&) = delete;
  ReplayData& operator=(ReplayData&&) = delete;
  ~ReplayData() {
    if (data_ == nullptr) return;
    data_->~Data();
    ::operator delete(buffer_, std::align_val_t(64));
  }
  engine::Data& data() { return *data_; }

 private:
  char* buffer_ = nullptr;
  engine::Data* data_ = nullptr;
};

std::vector<nn::Matrix> RandomActions() {
  std::mt19937_64 gen(17);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<nn::Matrix> sets(kNumActionSets, nn::Matrix(kNumEnvs, env::kActionDim));
  for (auto& a : sets) {
    for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = u(gen);
  }
  return sets;
}

void BM_EnvStep(benchmark::State& state) {
  const bool rough = state.range(0) != 0;
  const int threads = static_cast<int>(state.range(1));
  env::LocomotionEnv e(BenchConfig(rough, threads));
  const std::vector<nn::Matrix> actions = RandomActions();
  ppo::VecEnvOutput out;
  e.Reset(1, &out);
  for (int k = 0; k < 50; ++k) e.Step(actions[k % kNumActionSets], &out);  // warm-up
  int k = 0;
  const std::int64_t allocs_before = testing::AllocationCount();
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    e.Step(actions[k++ % kNumActionSets], &out);
    benchmark::DoNotOptimize(out.rewards.data());
  }
  const double cpu = ProcessCpuSeconds() - cpu0;
  const double iters = static_cast<double>(state.iterations());
  state.counters["env_steps_per_cpu_s"] = iters * kNumEnvs / cpu;
  state.SetItemsProcessed(state.iterations() * kNumEnvs);
  state.counters["env_steps_per_s_per_core"] =
      benchmark::Counter(iters * kNumEnvs / threads, benchmark::Counter::kIsRate);
  state.counters["allocs_per_iter"] =
      static_cast<double>(testing::AllocationCount() - allocs_before) / iters;
  state.counters["divergences"] = static_cast<double>(e.divergence_count());
  state.SetLabel(rough ? "rough" : "flat");
}
BENCHMARK(BM_EnvStep)
    ->ArgNames({"rough", "threads"})
    ->Args({0, 1})
    ->Args({0, 2})
    ->Args({1, 1})
    ->Args({1, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_EnvOutsidePhysics(benchmark::State& state) {
  const bool rough = state.range(0) != 0;
  env::EnvConfig config = BenchConfig(rough, 1);
  config.termination.base_contact = false;
  config.termination.thigh_contact = false;
  config.termination.max_tilt = 3.2;
  env::LocomotionEnv e(config);
  const std::vector<nn::Matrix> actions = RandomActions();
  ppo::VecEnvOutput out;
  e.Reset(1, &out);
  for (int k = 0; k < 50; ++k) e.Step(actions[k % kNumActionSets], &out);
  std::string saved;
  e.SaveState(&saved);
  struct Inputs {
    engine::VecJ q_target;
    engine::Vec3 force, torque;
  };
  std::vector<Inputs> recorded(static_cast<std::size_t>(kReplaySteps * kNumEnvs));
  double t_env = 0.0, t_phys = 0.0;
  int exact = 0;
  for (auto _ : state) {
    // Record the inputs the env gives the physics.
    e.LoadState(saved);
    for (int k = 0; k < kReplaySteps; ++k) {
      e.Step(actions[k % kNumActionSets], &out);
      for (int i = 0; i < kNumEnvs; ++i) {
        const engine::Data& d = e.data(i);
        recorded[k * kNumEnvs + i] = {d.q_target, d.external_force_W, d.external_torque_W};
      }
    }
    std::vector<engine::VecQ> final_q(kNumEnvs);
    for (int i = 0; i < kNumEnvs; ++i) final_q[i] = e.data(i).q;
    // Time the env.
    e.LoadState(saved);
    std::vector<engine::Model> models;
    std::vector<ReplayData> datas;
    for (int i = 0; i < kNumEnvs; ++i) {
      models.push_back(e.model(i));
      datas.emplace_back(e.data(i));
    }
    const double t0 = ThreadCpuSeconds();
    for (int k = 0; k < kReplaySteps; ++k) e.Step(actions[k % kNumActionSets], &out);
    const double t1 = ThreadCpuSeconds();
    // Time the physics alone on the same inputs.
    const terrains::Heightfield& terrain = e.curriculum().world();
    for (int k = 0; k < kReplaySteps; ++k) {
      for (int i = 0; i < kNumEnvs; ++i) {
        const Inputs& in = recorded[k * kNumEnvs + i];
        engine::Data& d = datas[i].data();
        d.q_target = in.q_target;
        d.external_force_W = in.force;
        d.external_torque_W = in.torque;
        for (int s = 0; s < config.substeps; ++s) engine::Step(models[i], terrain, &d);
      }
    }
    const double t2 = ThreadCpuSeconds();
    t_env += t1 - t0;
    t_phys += t2 - t1;
    exact = 0;
    for (int i = 0; i < kNumEnvs; ++i) exact += datas[i].data().q == final_q[i] ? 1 : 0;
  }
  state.counters["outside_physics_share"] = 1.0 - t_phys / t_env;
  state.counters["env_us_per_env_step"] =
      1e6 * t_env / (state.iterations() * kReplaySteps * kNumEnvs);
  state.counters["physics_us_per_env_step"] =
      1e6 * t_phys / (state.iterations() * kReplaySteps * kNumEnvs);
  state.counters["replay_same_trajectory"] = exact;
  state.counters["divergences"] = static_cast<double>(e.divergence_count());
  state.SetLabel(rough ? "rough" : "flat");
}
BENCHMARK(BM_EnvOutsidePhysics)
    ->ArgName("rough")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(3)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace springbok

BENCHMARK_MAIN();
