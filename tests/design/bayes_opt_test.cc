// BayesOpt on the standard benchmarks of issue 8 (each check over 20 seeds), plus its contract:
// errors on bad results, feasible and distinct batches, determinism and exact save/restore.
#include "design/bayes_opt.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <random>
#include <vector>

#include "design/sobol.h"
#include "design/test_functions.h"

namespace springbok::design {
namespace {

constexpr int kSeeds = 20;

BayesOptOptions OptionsFor(const TestFunction& t, std::uint64_t seed) {
  BayesOptOptions o;
  o.lower = t.lower;
  o.upper = t.upper;
  o.constraint = t.constraint;
  o.seed = seed;
  return o;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct RunResult {
  double best_observed = 0.0;  // min of the observed values
  double true_at_recommendation = 0.0;
  bool recommendations_feasible = true;  // after every evaluation
};

// budget evaluations of t (plus Gaussian noise of standard deviation noise_sd, told to the
// optimiser as a known variance), the first num_initial from the Sobol design (0: default).
RunResult RunBo(const TestFunction& t, int budget, int num_initial, std::uint64_t seed,
                double noise_sd = 0.0) {
  BayesOptOptions o = OptionsFor(t, seed);
  o.num_initial = num_initial;
  BayesOpt bo(o);
  std::mt19937_64 noise_rng(seed + 1000);
  std::normal_distribution<double> noise(0.0, noise_sd > 0 ? noise_sd : 1.0);
  RunResult r;
  r.best_observed = std::numeric_limits<double>::infinity();
  for (int i = 0; i < budget; ++i) {
    const Eigen::VectorXd x = bo.Ask()[0];
    const double y = t.f(x) + (noise_sd > 0 ? noise(noise_rng) : 0.0);
    bo.Tell(x, y, noise_sd * noise_sd);
    r.best_observed = std::min(r.best_observed, y);
    if (t.constraint && t.constraint(bo.Recommend().x) < 0.0) r.recommendations_feasible = false;
  }
  r.true_at_recommendation = t.f(bo.Recommend().x);
  return r;
}

// Sobol search: the first `budget` feasible points of a scrambled Sobol sequence. Returns the
// point of smallest (possibly noisy) observed value.
Eigen::VectorXd SobolSearch(const TestFunction& t, int budget, std::uint64_t seed,
                            double noise_sd = 0.0) {
  const ScrambledSobol sobol(t.dim(), seed + 77);
  std::mt19937_64 noise_rng(seed + 2000);
  std::normal_distribution<double> noise(0.0, noise_sd > 0 ? noise_sd : 1.0);
  Eigen::VectorXd best_x;
  double best_y = std::numeric_limits<double>::infinity();
  for (int i = 0, used = 0; used < budget; ++i) {
    const Eigen::VectorXd x = t.lower + sobol.Points(i, 1).col(0).cwiseProduct(t.upper - t.lower);
    if (t.constraint && t.constraint(x) < 0.0) continue;
    ++used;
    const double y = t.f(x) + (noise_sd > 0 ? noise(noise_rng) : 0.0);
    if (y < best_y) best_y = y, best_x = x;
  }
  return best_x;
}

// Check 3: 10 Sobol + 40 BO evaluations of Branin; mean best value <= 0.400.
TEST(BayesOptTest, BraninMeanBestAfterFiftyEvaluations) {
  const TestFunction t = Branin();
  double sum = 0.0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const RunResult r = RunBo(t, 50, 10, seed);
    std::printf("branin seed %2d: best %.6f, at recommendation %.6f\n", seed, r.best_observed,
                r.true_at_recommendation);
    sum += r.best_observed;
  }
  const double mean = sum / kSeeds;
  std::printf("branin: mean best %.6f over %d seeds (f* = %.6f)\n", mean, kSeeds, t.f_star);
  EXPECT_LE(mean, 0.400);
}

// Check 4: Hartmann-6, 100 evaluations: median regret <= 1e-2, at most 25% of seeds stuck at the
// local minimum -3.2032 (best value not below halfway between it and f*).
TEST(BayesOptTest, Hartmann6RegretAfterHundredEvaluations) {
  const TestFunction t = Hartmann6();
  std::vector<double> regret;
  int stuck = 0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const RunResult r = RunBo(t, 100, 0, seed);
    regret.push_back(r.best_observed - t.f_star);
    if (r.best_observed > 0.5 * (kHartmann6LocalMin + t.f_star)) ++stuck;
    std::printf("hartmann6 seed %2d: best %.6f, regret %.3g, at recommendation %.6f\n", seed,
                r.best_observed, regret.back(), r.true_at_recommendation);
  }
  const double median = Median(regret);
  std::printf("hartmann6: median regret %.3g, stuck %d of %d\n", median, stuck, kSeeds);
  EXPECT_LE(median, 1e-2);
  EXPECT_LE(stuck, kSeeds / 4);
}

// Check 5: constrained Branin, 50 evaluations: every recommendation feasible; median regret of
// the recommendation beats Sobol search with the same budget by 10x.
TEST(BayesOptTest, ConstrainedBraninBeatsSobolSearchTenfold) {
  const TestFunction t = BraninDisk();
  std::vector<double> bo_regret, sobol_regret;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const RunResult r = RunBo(t, 50, 0, seed);
    EXPECT_TRUE(r.recommendations_feasible) << "seed " << seed;
    bo_regret.push_back(r.true_at_recommendation - t.f_star);
    sobol_regret.push_back(t.f(SobolSearch(t, 50, seed)) - t.f_star);
    std::printf("branin_disk seed %2d: BO regret %.3g, Sobol regret %.3g\n", seed, bo_regret.back(),
                sobol_regret.back());
  }
  const double bo = Median(bo_regret), sobol = Median(sobol_regret);
  std::printf("branin_disk: median regret BO %.3g, Sobol %.3g, ratio %.1f\n", bo, sobol,
              sobol / bo);
  EXPECT_GE(*std::min_element(bo_regret.begin(), bo_regret.end()), -1e-9);  // all feasible
  EXPECT_LE(10.0 * bo, sobol);
}

// Check 6: Branin plus N(0, 1) noise: the true value at BO's recommendation after 50 evaluations
// (10 Sobol + 40 BO, noise variance 1 told to the optimiser, as a Monte-Carlo estimate's standard
// error would be) is below the true value at the best-observed of 50 Sobol points in at least
// 90% of seeds.
TEST(BayesOptTest, NoisyBraninRecommendationBeatsBestObservedSobolPoint) {
  const TestFunction t = Branin();
  int wins = 0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const RunResult r = RunBo(t, 50, 10, seed, 1.0);
    const double sobol = t.f(SobolSearch(t, 50, seed, 1.0));
    wins += r.true_at_recommendation < sobol;
    std::printf("noisy branin seed %2d: BO %.4f, Sobol %.4f\n", seed, r.true_at_recommendation,
                sobol);
  }
  std::printf("noisy branin: BO better in %d of %d seeds\n", wins, kSeeds);
  EXPECT_GE(wins, (9 * kSeeds + 9) / 10);
}

// Check 7: save, restore and continue gives the same suggestions as an uninterrupted run.
TEST(BayesOptTest, SaveRestoreContinuesIdentically) {
  const TestFunction t = BraninDisk();
  const std::string path =
      (std::filesystem::temp_directory_path() / "springbok_bayes_opt_state.txt").string();
  for (int seed = 0; seed < kSeeds; ++seed) {
    const int total = 16, cut = 3 + seed % 12;  // cut in the Sobol phase and in the GP phase
    BayesOpt a(OptionsFor(t, seed));
    std::vector<Eigen::VectorXd> uninterrupted;
    for (int i = 0; i < total; ++i) {
      uninterrupted.push_back(a.Ask()[0]);
      a.Tell(uninterrupted.back(), t.f(uninterrupted.back()));
    }
    BayesOpt b(OptionsFor(t, seed));
    for (int i = 0; i < cut; ++i) {
      const Eigen::VectorXd x = b.Ask()[0];
      b.Tell(x, t.f(x));
    }
    b.Save(path);
    BayesOpt c = BayesOpt::Load(path, OptionsFor(t, seed));
    for (int i = cut; i < total; ++i) {
      const Eigen::VectorXd x = c.Ask()[0];
      ASSERT_EQ(x, uninterrupted[i]) << "seed " << seed << " evaluation " << i;
      c.Tell(x, t.f(x));
    }
    EXPECT_EQ(c.Recommend().x, a.Recommend().x);
  }
  // A state file for another problem is refused with the file and key named.
  BayesOptOptions other = OptionsFor(t, 0);
  other.upper[1] = 14.0;
  try {
    BayesOpt::Load(path, other);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'upper'"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
}

TEST(BayesOptTest, SameSeedGivesSameRun) {
  const TestFunction t = Hartmann3();
  for (int seed = 0; seed < kSeeds; ++seed) {
    BayesOpt a(OptionsFor(t, seed)), b(OptionsFor(t, seed));
    for (int i = 0; i < 10; ++i) {
      const Eigen::VectorXd xa = a.Ask()[0], xb = b.Ask()[0];
      ASSERT_EQ(xa, xb) << "seed " << seed;
      a.Tell(xa, t.f(xa));
      b.Tell(xb, t.f(xb));
    }
  }
}

TEST(BayesOptTest, RejectsNonFiniteResultsAndDesignsOutsideTheBox) {
  BayesOpt bo(OptionsFor(Branin(), 1));
  const Eigen::VectorXd x = bo.Ask()[0];
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      bo.Tell(x, bad);
      FAIL() << "expected an exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(bo.Tell(Eigen::Vector2d(11.0, 1.0), 1.0), std::invalid_argument);
  EXPECT_THROW(bo.Tell(Eigen::Vector3d(1.0, 1.0, 1.0), 1.0), std::invalid_argument);
  EXPECT_TRUE(bo.observations().empty());
}

TEST(BayesOptTest, InitialDesignHasDefaultSizeAndRespectsTheConstraint) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    const TestFunction t = seed % 2 ? BraninDisk() : Hartmann6();
    BayesOpt bo(OptionsFor(t, seed));
    const int expected = std::max(5, 2 * t.dim());
    for (int i = 0; i < expected; ++i) {
      const Eigen::VectorXd x = bo.Ask()[0];
      if (t.constraint) {
        EXPECT_GE(t.constraint(x), 0.0);
      }
      bo.Tell(x, t.f(x));
    }
    EXPECT_TRUE(bo.theta().size() == 0) << "no GP fit during the initial design";
    bo.Tell(bo.Ask()[0], 0.0);
    EXPECT_EQ(bo.theta().size(), t.dim() + 2) << "the GP is used after the initial design";
  }
}

TEST(BayesOptTest, BatchSuggestionsAreFeasibleAndSpreadOut) {
  for (int seed = 0; seed < kSeeds; ++seed) {
    const TestFunction t = BraninDisk();
    BayesOpt bo(OptionsFor(t, seed));
    for (int i = 0; i < 8; ++i) {
      const Eigen::VectorXd x = bo.Ask()[0];
      bo.Tell(x, t.f(x));
    }
    const std::vector<Eigen::VectorXd> batch = bo.Ask(5);
    ASSERT_EQ(batch.size(), 5u);
    const Eigen::VectorXd range = t.upper - t.lower;
    for (std::size_t a = 0; a < batch.size(); ++a) {
      EXPECT_GE(t.constraint(batch[a]), 0.0);
      for (const Observation& o : bo.observations()) {
        EXPECT_GE((batch[a] - o.x).cwiseQuotient(range).norm(), bo.options().min_distance);
      }
      for (std::size_t b = 0; b < a; ++b) {
        EXPECT_GE((batch[a] - batch[b]).cwiseQuotient(range).norm(), bo.options().batch_separation)
            << "seed " << seed << " suggestions " << a << ", " << b;
      }
    }
  }
}

}  // namespace
}  // namespace springbok::design
