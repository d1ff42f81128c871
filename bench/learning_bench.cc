// Learning-core benchmarks: forward+backward throughput of the teacher's networks and the GRU
// student at training batch sizes, Eigen's plain GEMM on the same shapes for reference, and a full
// PPO update.
//
//   build/bench/learning_bench [--benchmark_filter=...]
//
// Threads: the argument `threads` runs the body inside a tbb::task_arena of that size. Eigen's
// GEMM is single-threaded here (no OpenMP), so the fraction printed at the end compares our
// 1-thread pass with the plain GEMMs of the same shapes: forward X_l W_l for every layer, backward
// X_l^T dZ_l for every layer and dZ_l W_l^T for every layer but the first.
#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "learning/nn/gaussian.h"
#include "learning/nn/gru.h"
#include "learning/nn/mlp.h"
#include "learning/ppo/ppo.h"
#include "tests/support/alloc_counter.h"

namespace springbok {
namespace {

using nn::Matrix;
using nn::Vector;

constexpr int kBatch = 4096;

Matrix RandomMatrix(int rows, int cols, std::mt19937_64* rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(*rng);
  return m;
}

nn::MlpShape ActorShape() {
  nn::MlpShape s;
  s.widths = {133 + 16, 256, 128, 64, 16};
  return s;
}
nn::MlpShape CriticShape() {
  nn::MlpShape s;
  s.widths = {179, 256, 128, 64, 1};
  return s;
}

// An MLP with weights, a batch of inputs and an output gradient.
class MlpFixture : public benchmark::Fixture {
 public:
  void Setup(const nn::MlpShape& shape) {
    shape_ = shape;
    std::mt19937_64 rng(1);
    theta_.resize(shape_.NumParams());
    nn::InitMlp(shape_, &rng, theta_.data());
    grad_.resize(shape_.NumParams());
    X_ = RandomMatrix(kBatch, shape_.in(), &rng);
    dY_ = RandomMatrix(kBatch, shape_.out(), &rng);
    // Plain-GEMM operands of the same shapes.
    W_.clear();
    A_.clear();
    Z_.clear();
    dW_.clear();
    dA_.clear();
    for (int l = 0; l < shape_.NumLayers(); ++l) {
      W_.push_back(RandomMatrix(shape_.widths[l], shape_.widths[l + 1], &rng));
      A_.push_back(RandomMatrix(kBatch, shape_.widths[l], &rng));
      Z_.push_back(Matrix(kBatch, shape_.widths[l + 1]));
      dW_.push_back(Matrix(shape_.widths[l], shape_.widths[l + 1]));
      dA_.push_back(Matrix(kBatch, shape_.widths[l]));
    }
  }

  void RunOurs(benchmark::State& state) {
    tbb::task_arena arena(static_cast<int>(state.range(0)));
    arena.execute([&] {
      nn::MlpForward(shape_, theta_.data(), X_, &ws_);  // warm-up, sizes the workspace
      nn::MlpBackward(shape_, theta_.data(), X_, dY_, &ws_, grad_.data(), nullptr);
      testing::AllocationScope allocs;
      for (auto _ : state) {
        const Matrix& y = nn::MlpForward(shape_, theta_.data(), X_, &ws_);
        benchmark::DoNotOptimize(y.data());
        nn::MlpBackward(shape_, theta_.data(), X_, dY_, &ws_, grad_.data(), nullptr);
        benchmark::DoNotOptimize(grad_.data());
        benchmark::ClobberMemory();
      }
      state.counters["allocs_per_iter"] =
          static_cast<double>(allocs.Count()) / static_cast<double>(state.iterations());
    });
    state.SetItemsProcessed(state.iterations() * kBatch);
  }

  void RunEigen(benchmark::State& state) {
    const int L = shape_.NumLayers();
    for (auto _ : state) {
      for (int l = 0; l < L; ++l) Z_[l].noalias() = A_[l] * W_[l];
      for (int l = 0; l < L; ++l) dW_[l].noalias() = A_[l].transpose() * Z_[l];
      for (int l = 1; l < L; ++l) dA_[l].noalias() = Z_[l] * W_[l].transpose();
      benchmark::DoNotOptimize(dW_[0].data());
      benchmark::DoNotOptimize(dA_[1].data());
      benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * kBatch);
  }

 protected:
  nn::MlpShape shape_;
  Vector theta_, grad_;
  Matrix X_, dY_;
  nn::MlpWorkspace ws_;
  std::vector<Matrix> W_, A_, Z_, dW_, dA_;
};

BENCHMARK_DEFINE_F(MlpFixture, BM_NnActorForwardBackward)(benchmark::State& state) {
  Setup(ActorShape());
  RunOurs(state);
}
BENCHMARK_DEFINE_F(MlpFixture, BM_NnCriticForwardBackward)(benchmark::State& state) {
  Setup(CriticShape());
  RunOurs(state);
}
BENCHMARK_DEFINE_F(MlpFixture, BM_EigenGemmActorShapes)(benchmark::State& state) {
  Setup(ActorShape());
  RunEigen(state);
}
BENCHMARK_DEFINE_F(MlpFixture, BM_EigenGemmCriticShapes)(benchmark::State& state) {
  Setup(CriticShape());
  RunEigen(state);
}
BENCHMARK_REGISTER_F(MlpFixture, BM_NnActorForwardBackward)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_REGISTER_F(MlpFixture, BM_NnCriticForwardBackward)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_REGISTER_F(MlpFixture, BM_EigenGemmActorShapes)
    ->ArgName("threads")
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_REGISTER_F(MlpFixture, BM_EigenGemmCriticShapes)
    ->ArgName("threads")
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// GRU student: 133 inputs, hidden 256, one layer, 64 sequences of 50 steps (3200 samples).
class GruFixture : public benchmark::Fixture {
 public:
  static constexpr int kSteps = 50, kSequences = 64;
  void SetUp(const benchmark::State&) override {
    shape_ = {133, 256, 1};
    std::mt19937_64 rng(2);
    theta_.resize(shape_.NumParams());
    nn::InitGru(shape_, &rng, theta_.data());
    grad_.resize(shape_.NumParams());
    X_ = RandomMatrix(kSteps * kSequences, 133, &rng);
    dY_ = RandomMatrix(kSteps * kSequences, 256, &rng);
    h0_ = Matrix::Zero(kSequences, 256);
    starts_ = Matrix::Zero(kSteps, kSequences);
    for (int b = 0; b < kSequences; ++b) starts_((7 * b) % kSteps, b) = 1.0f;
  }

 protected:
  nn::GruShape shape_;
  Vector theta_, grad_;
  Matrix X_, dY_, h0_, starts_;
  nn::GruWorkspace ws_;
};

BENCHMARK_DEFINE_F(GruFixture, BM_NnGruForwardBackward)(benchmark::State& state) {
  tbb::task_arena arena(static_cast<int>(state.range(0)));
  arena.execute([&] {
    nn::GruForward(shape_, theta_.data(), X_, h0_, starts_, kSteps, &ws_);
    nn::GruBackward(shape_, theta_.data(), X_, starts_, dY_, &ws_, grad_.data(), nullptr, nullptr);
    testing::AllocationScope allocs;
    for (auto _ : state) {
      const Matrix& h = nn::GruForward(shape_, theta_.data(), X_, h0_, starts_, kSteps, &ws_);
      benchmark::DoNotOptimize(h.data());
      nn::GruBackward(shape_, theta_.data(), X_, starts_, dY_, &ws_, grad_.data(), nullptr,
                      nullptr);
      benchmark::DoNotOptimize(grad_.data());
      benchmark::ClobberMemory();
    }
    state.counters["allocs_per_iter"] =
        static_cast<double>(allocs.Count()) / static_cast<double>(state.iterations());
  });
  state.SetItemsProcessed(state.iterations() * kSteps * kSequences);
}
BENCHMARK_REGISTER_F(GruFixture, BM_NnGruForwardBackward)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// A full PPO update (5 epochs x 4 minibatches of 25,000) of the teacher (default sizes) on a
// rollout of 100,000 samples (25 steps x 4000 envs) of random data.
class PpoFixture : public benchmark::Fixture {
 public:
  void SetUp(const benchmark::State&) override {
    ac0_ = ppo::MakeActorCritic(ppo::ActorCriticConfig{}, 3);
    std::mt19937_64 rng(4);
    const int T = 25, N = 4000;
    storage_.Resize(T, N, 133, 46, 16);
    storage_.obs = RandomMatrix(T * N, 133, &rng);
    storage_.privileged = RandomMatrix(T * N, 46, &rng);
    ppo::ActorCriticWorkspace ws;
    storage_.mu = ppo::ActorForward(ac0_, storage_.obs, storage_.privileged, &ws);
    storage_.log_std = ac0_.log_std();
    nn::GaussianSample(storage_.mu, storage_.log_std, &rng, storage_.actions);
    nn::GaussianLogProb(storage_.mu, storage_.log_std, storage_.actions, storage_.log_probs);
    storage_.values = ppo::CriticForward(ac0_, storage_.obs, storage_.privileged, &ws).col(0);
    storage_.rewards = RandomMatrix(T * N, 1, &rng).col(0);
    ppo::ComputeReturns(0.99f, 0.95f, Vector::Zero(N), &storage_);
    ppo::NormalizeAdvantages(&storage_);
  }

 protected:
  ppo::ActorCritic ac0_;
  ppo::RolloutStorage storage_;
};

BENCHMARK_DEFINE_F(PpoFixture, BM_PpoUpdate)(benchmark::State& state) {
  const ppo::PpoConfig config;
  tbb::task_arena arena(static_cast<int>(state.range(0)));
  arena.execute([&] {
    ppo::PpoWorkspace ws;
    {
      // Warm-up: one epoch sizes the workspace for minibatches of 25,000.
      ppo::PpoConfig one_epoch = config;
      one_epoch.num_learning_epochs = 1;
      ppo::ActorCritic ac = ac0_;
      nn::AdamState adam;
      adam.Reset(ac.num_params);
      float lr = config.learning_rate;
      std::mt19937_64 rng(5);
      ppo::PpoUpdate(one_epoch, storage_, &ac, &adam, &lr, &rng, &ws);
    }
    std::int64_t allocs = 0;
    for (auto _ : state) {
      state.PauseTiming();
      ppo::ActorCritic ac = ac0_;
      nn::AdamState adam;
      adam.Reset(ac.num_params);
      float lr = config.learning_rate;
      std::mt19937_64 rng(5);
      state.ResumeTiming();
      testing::AllocationScope scope;
      const ppo::PpoUpdateStats stats =
          ppo::PpoUpdate(config, storage_, &ac, &adam, &lr, &rng, &ws);
      allocs += scope.Count();
      benchmark::DoNotOptimize(stats);
      benchmark::DoNotOptimize(ac.theta.data());
    }
    state.counters["allocs_per_iter"] =
        static_cast<double>(allocs) / static_cast<double>(state.iterations());
  });
  state.SetItemsProcessed(state.iterations() * storage_.size() * config.num_learning_epochs);
}
BENCHMARK_REGISTER_F(PpoFixture, BM_PpoUpdate)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(2);

// Console output plus, at the end, our 1-thread throughput as a fraction of Eigen's plain GEMMs.
class FractionReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      // With --benchmark_repetitions, use the median.
      if (run.run_type == Run::RT_Aggregate && run.aggregate_name != "median") continue;
      auto it = run.counters.find("items_per_second");
      // Names end in "/real_time"; key by the part before it.
      std::string name = run.benchmark_name();
      name = name.substr(0, name.find("/real_time"));
      if (it != run.counters.end()) rate_[name] = it->second;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    for (const char* net : {"Actor", "Critic"}) {
      const std::string ours = std::string("MlpFixture/BM_Nn") + net + "ForwardBackward/threads:1";
      const std::string eigen = std::string("MlpFixture/BM_EigenGemm") + net + "Shapes/threads:1";
      if (rate_.count(ours) && rate_.count(eigen)) {
        std::printf("fraction of Eigen GEMM throughput, %s, 1 thread: %.2f\n", net,
                    rate_[ours] / rate_[eigen]);
      }
    }
  }

 private:
  std::map<std::string, double> rate_;
};

}  // namespace
}  // namespace springbok

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  springbok::FractionReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
