#include "tools/throughput.h"

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include "engine/data.h"
#include "engine/kinematics.h"
#include "engine/step.h"
#include "robots/standing.h"

namespace springbok::tools {
namespace {

struct Robot {
  explicit Robot(const engine::Model& model, std::uint64_t seed) : data(model), rng(seed) {}
  engine::Data data;
  std::mt19937_64 rng;
  double x = 0.0, y = 0.0;  // spawn spot
  int steps_since_target = 0;
  int steps_since_reset = 0;
  int resets = 0;
  std::int64_t contacts = 0;  // summed over the steps taken
  std::int64_t sweeps = 0;
};

// Puts the robot back in its standing pose, 1 cm above the ground; the collision scratch is kept.
void ResetStanding(const engine::Model& model, const terrains::Heightfield& terrain, Robot* robot) {
  robots::PlaceStanding(model, terrain, robot->x, robot->y, &robot->data, 0.01);
  robot->steps_since_reset = 0;
}

bool Fallen(const terrains::Heightfield& terrain, const engine::Data& d) {
  const engine::Mat3 R = engine::BaseRotation(d.q);
  return d.q[2] - terrain.Height(d.q[0], d.q[1]) < 0.2 || R(2, 2) < 0.5;
}

void SampleTargets(const engine::Model& model, Robot* robot) {
  for (int j = 0; j < engine::kNumJoints; ++j) {
    const double lo = std::max(model.q_lower[j], model.q_stand[j] - 0.5);
    const double hi = std::min(model.q_upper[j], model.q_stand[j] + 0.5);
    robot->data.q_target[j] = std::uniform_real_distribution<double>(lo, hi)(robot->rng);
  }
  robot->steps_since_target = 0;
}

}  // namespace

std::vector<ThroughputResult> MeasureThroughput(const engine::Model& model,
                                                const terrains::Heightfield& terrain,
                                                const ThroughputConfig& config) {
  if (config.robots < 1) throw std::invalid_argument("bench: robots must be >= 1");
  if (config.rounds < 0) throw std::invalid_argument("bench: rounds must be >= 0");
  if (config.rounds == 0 && !(config.seconds > 0.0)) {
    throw std::invalid_argument("bench: seconds must be > 0");
  }
  const int target_steps =
      std::max(1, static_cast<int>(std::lround(config.target_period / model.options.dt)));
  const int episode_steps =
      std::max(1, static_cast<int>(std::lround(config.episode_length / model.options.dt)));
  // Each robot advances this many steps per parallel task, so scheduling costs stay negligible.
  constexpr int kStepsPerTask = 100;

  std::vector<ThroughputResult> results;
  for (int threads : config.threads) {
    if (threads < 1) throw std::invalid_argument("bench: thread counts must be >= 1");
    std::vector<Robot> robots;
    robots.reserve(config.robots);
    for (int i = 0; i < config.robots; ++i) {
      Robot& r = robots.emplace_back(model, config.seed * 1000003 + static_cast<std::uint64_t>(i));
      const Eigen::Vector2d centre = 0.5 * (terrain.origin() + terrain.far_corner());
      r.x = centre.x() + std::uniform_real_distribution<double>(-2.0, 2.0)(r.rng);
      r.y = centre.y() + std::uniform_real_distribution<double>(-2.0, 2.0)(r.rng);
      ResetStanding(model, terrain, &r);
      SampleTargets(model, &r);
    }
    oneapi::tbb::task_arena arena(threads);
    std::int64_t steps = 0;
    std::vector<double> round_rates;  // steps/s per thread of each round
    const auto start = std::chrono::steady_clock::now();
    double elapsed = 0.0;
    while (config.rounds > 0 ? static_cast<int>(round_rates.size()) < config.rounds
                             : elapsed < config.seconds) {
      const auto round_start = std::chrono::steady_clock::now();
      arena.execute([&] {
        oneapi::tbb::parallel_for(0, config.robots, [&](int i) {
          Robot& r = robots[i];
          for (int s = 0; s < kStepsPerTask; ++s) {
            if (r.steps_since_reset >= episode_steps || Fallen(terrain, r.data)) {
              ResetStanding(model, terrain, &r);
              ++r.resets;
            }
            if (r.steps_since_target >= target_steps) SampleTargets(model, &r);
            engine::Step(model, terrain, &r.data);
            r.contacts += r.data.contacts.count;
            r.sweeps += r.data.solver.iterations;
            ++r.steps_since_target;
            ++r.steps_since_reset;
          }
        });
      });
      const auto round_end = std::chrono::steady_clock::now();
      const std::int64_t round_steps = static_cast<std::int64_t>(config.robots) * kStepsPerTask;
      steps += round_steps;
      round_rates.push_back(static_cast<double>(round_steps) / threads /
                            std::chrono::duration<double>(round_end - round_start).count());
      elapsed = std::chrono::duration<double>(round_end - start).count();
    }
    ThroughputResult res;
    res.threads = threads;
    res.steps = steps;
    res.wall_seconds = elapsed;
    res.steps_per_second = static_cast<double>(steps) / elapsed;
    res.steps_per_second_per_thread = res.steps_per_second / threads;
    std::int64_t contacts = 0, sweeps = 0;
    for (const Robot& r : robots) {
      res.resets += r.resets;
      contacts += r.contacts;
      sweeps += r.sweeps;
    }
    res.contacts_per_step = static_cast<double>(contacts) / static_cast<double>(steps);
    res.sweeps_per_step = static_cast<double>(sweeps) / static_cast<double>(steps);
    res.rounds = static_cast<int>(round_rates.size());
    std::sort(round_rates.begin(), round_rates.end());
    const std::size_t n = round_rates.size();
    res.median_round_per_thread =
        n % 2 == 1 ? round_rates[n / 2] : 0.5 * (round_rates[n / 2 - 1] + round_rates[n / 2]);
    res.min_round_per_thread = round_rates.front();
    res.max_round_per_thread = round_rates.back();
    results.push_back(res);
  }
  return results;
}

}  // namespace springbok::tools
