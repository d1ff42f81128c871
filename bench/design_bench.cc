// Bayesian-optimisation benchmarks: one BayesOpt::Ask (GP hyperparameter fit + acquisition
// optimisation) with 25, 100 and 300 observations of a 4-D function. Target (issue 8): under
// 100 ms at 100 observations.
//
//   build/bench/design_bench [--benchmark_repetitions=5 --benchmark_report_aggregates_only=true]
//
// Each iteration asks a fresh copy of a prepared optimiser whose hyperparameters are warm from a
// previous Ask, as in a running optimisation loop; allocs_per_iter counts global operator new.
#include <benchmark/benchmark.h>

#include <memory>

#include "design/bayes_opt.h"
#include "design/sobol.h"
#include "design/test_functions.h"
#include "tests/support/alloc_counter.h"

namespace springbok {
namespace {

using design::BayesOpt;

// An optimiser holding state.range(0) Sobol observations of 4-D Rosenbrock (a skewed, smooth
// objective that exercises the power transform), warmed by one Ask.
class BayesOptFixture : public benchmark::Fixture {
 public:
  void SetUp(const benchmark::State& state) override {
    const design::TestFunction f = design::Rosenbrock(4);
    design::BayesOptOptions options;
    options.lower = f.lower;
    options.upper = f.upper;
    options.seed = 1;
    bo_ = std::make_unique<BayesOpt>(options);
    const int n = static_cast<int>(state.range(0));
    const Eigen::MatrixXd u = design::ScrambledSobol(4, 7).Points(0, n);
    for (int i = 0; i < n; ++i) {
      const Eigen::VectorXd x = f.lower + u.col(i).cwiseProduct(f.upper - f.lower);
      bo_->Tell(x, f.f(x));
    }
    bo_->Ask();  // warm hyperparameters
  }
  void TearDown(const benchmark::State&) override { bo_.reset(); }

 protected:
  std::unique_ptr<BayesOpt> bo_;
};

BENCHMARK_DEFINE_F(BayesOptFixture, BM_DesignBayesOptAsk)(benchmark::State& state) {
  const testing::AllocationScope scope;
  for (auto _ : state) {
    state.PauseTiming();
    BayesOpt bo = *bo_;  // same state every iteration
    state.ResumeTiming();
    benchmark::DoNotOptimize(bo.Ask());
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["allocs_per_iter"] =
      benchmark::Counter(static_cast<double>(scope.Count()) / state.iterations());
}
BENCHMARK_REGISTER_F(BayesOptFixture, BM_DesignBayesOptAsk)
    ->Arg(25)
    ->Arg(100)
    ->Arg(300)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace springbok

BENCHMARK_MAIN();
