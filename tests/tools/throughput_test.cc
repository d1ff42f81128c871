// `springbok bench` (tools/throughput.h): the bookkeeping of the rates it prints and its errors.
#include "tools/throughput.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "robots/anymal_c.h"
#include "terrains/generators.h"

namespace springbok::tools {
namespace {

terrains::Heightfield Terrain(terrains::TerrainType type) {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = 1;
  return terrains::Generate(type, params);
}

TEST(ThroughputTest, RoundsAddUpAndTheMedianLiesInTheirRange) {
  const engine::Model model = robots::AnymalC();
  ThroughputConfig config;
  config.robots = 3;
  config.seconds = 0.05;
  config.threads = {1, 2};
  const std::vector<ThroughputResult> results =
      MeasureThroughput(model, Terrain(terrains::TerrainType::kRough), config);
  ASSERT_EQ(results.size(), 2u);
  for (const ThroughputResult& r : results) {
    SCOPED_TRACE(r.threads);
    ASSERT_GE(r.rounds, 1);
    // Each round steps every robot 100 times.
    EXPECT_EQ(r.steps, static_cast<std::int64_t>(r.rounds) * config.robots * 100);
    EXPECT_GE(r.wall_seconds, config.seconds);
    EXPECT_NEAR(r.steps_per_second, r.steps / r.wall_seconds, 1e-9 * r.steps_per_second);
    EXPECT_NEAR(r.steps_per_second_per_thread * r.threads, r.steps_per_second,
                1e-9 * r.steps_per_second);
    EXPECT_GT(r.min_round_per_thread, 0.0);
    EXPECT_LE(r.min_round_per_thread, r.median_round_per_thread);
    EXPECT_LE(r.median_round_per_thread, r.max_round_per_thread);
    // The rounds cover all of the run but the loop's own bookkeeping, so the overall rate is no
    // higher than the fastest round's.
    EXPECT_LE(r.steps_per_second_per_thread, r.max_round_per_thread * (1.0 + 1e-9));
  }
  EXPECT_EQ(results[0].threads, 1);
  EXPECT_EQ(results[1].threads, 2);
}

// Fixed work (config.rounds): the same rounds on any thread count, and since each robot has its
// own random stream, the same steps: what they held (contacts, solver sweeps) agrees to the bit.
TEST(ThroughputTest, FixedRoundsSimulateTheSameStepsOnAnyThreadCount) {
  const engine::Model model = robots::AnymalC();
  ThroughputConfig config;
  config.robots = 3;
  config.rounds = 2;
  config.seconds = 1e-9;  // ignored: the rounds decide
  config.threads = {1, 2};
  const std::vector<ThroughputResult> results =
      MeasureThroughput(model, Terrain(terrains::TerrainType::kRough), config);
  ASSERT_EQ(results.size(), 2u);
  for (const ThroughputResult& r : results) {
    SCOPED_TRACE(r.threads);
    EXPECT_EQ(r.rounds, 2);
    EXPECT_EQ(r.steps, 2 * 3 * 100);
    // Standing and stepping on rough ground: at least the feet touch it on most steps, and every
    // step with a contact sweeps at least once.
    EXPECT_GT(r.contacts_per_step, 2.0);
    EXPECT_LT(r.contacts_per_step, 40.0);
    EXPECT_GE(r.sweeps_per_step, 1.0);
  }
  EXPECT_EQ(results[0].contacts_per_step, results[1].contacts_per_step);
  EXPECT_EQ(results[0].sweeps_per_step, results[1].sweeps_per_step);
  EXPECT_EQ(results[0].resets, results[1].resets);
}

TEST(ThroughputTest, RejectsEmptyOrNonPositiveSettings) {
  const engine::Model model = robots::AnymalC();
  const terrains::Heightfield flat = Terrain(terrains::TerrainType::kFlat);
  ThroughputConfig config;
  config.seconds = 0.01;
  config.robots = 0;
  EXPECT_THROW(MeasureThroughput(model, flat, config), std::invalid_argument);
  config.robots = 1;
  config.seconds = 0.0;
  EXPECT_THROW(MeasureThroughput(model, flat, config), std::invalid_argument);
  config.seconds = 0.01;
  config.threads = {0};
  EXPECT_THROW(MeasureThroughput(model, flat, config), std::invalid_argument);
  config.threads = {1};
  config.rounds = -1;
  EXPECT_THROW(MeasureThroughput(model, flat, config), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::tools
