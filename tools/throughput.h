// Physics throughput of many robots stepped in parallel: the `springbok bench` job.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::tools {

struct ThroughputConfig {
  int robots = 256;      // robots stepped side by side
  double seconds = 1.0;  // wall-clock budget per thread count (s), unless rounds > 0
  // > 0: exactly this many rounds (every robot 100 steps) per thread count instead of the time
  // budget: fixed work, the same steps simulated on any machine and by any build that does not
  // change the trajectories, so two runs compare like for like however fast each machine was.
  int rounds = 0;
  std::vector<int> threads{1, 2};  // thread counts to measure
  double target_period = 0.02;     // random PD targets resampled every 20 ms of sim time
  double episode_length = 10.0;    // robots are reset to standing after this much sim time (s)
  std::uint64_t seed = 1;
};

struct ThroughputResult {
  int threads = 0;
  std::int64_t steps = 0;  // physics steps taken over all robots
  double wall_seconds = 0.0;
  double steps_per_second = 0.0;
  double steps_per_second_per_thread = 0.0;
  std::int64_t resets = 0;  // falls and time-outs
  // What a step held, over all steps: contacts found (Data::contacts) and the contact solver's
  // sweeps (Data::solver.iterations). For a fixed number of rounds they do not depend on the
  // machine: two such runs whose steps/s differ but whose steps held the same work differ in
  // speed, not in content. (With a time budget the run's length, and so its mix of standing and
  // fallen robots, depends on the machine.)
  double contacts_per_step = 0.0;
  double sweeps_per_step = 0.0;
  // The run is a sequence of rounds (every robot 100 steps), each timed. The median round's rate
  // per thread is the figure a shared machine disturbs least: a round slowed by another process
  // moves the overall rate, not the median; so does the first round, faster while the robots
  // still stand. Min and max show the spread.
  int rounds = 0;
  double median_round_per_thread = 0.0;  // steps/s per thread
  double min_round_per_thread = 0.0;
  double max_round_per_thread = 0.0;
};

/// Steps config.robots copies of `model` on `terrain`, each started standing at its own spot of the
/// central 4 m x 4 m, under PD towards uniformly random targets within the joint limits (at most
/// +-0.5 rad about the standing pose), resampled every target_period; a robot that falls (base
/// within 0.2 m of the ground or tilted past 60 degrees) or reaches episode_length is reset to
/// standing. Measures each thread count in config.threads, for config.seconds of wall time or
/// config.rounds rounds, and returns the rates. Each robot has its own seeded random stream, so
/// what is simulated (and so contacts_per_step and sweeps_per_step for a fixed number of rounds)
/// does not depend on the thread count. Throws std::invalid_argument for robots < 1, rounds < 0,
/// a non-positive time budget without rounds, or a thread count < 1.
std::vector<ThroughputResult> MeasureThroughput(const engine::Model& model,
                                                const terrains::Heightfield& terrain,
                                                const ThroughputConfig& config);

}  // namespace springbok::tools
