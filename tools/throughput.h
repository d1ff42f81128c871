// Physics throughput of many robots stepped in parallel: the `springbok bench` job.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/model.h"

namespace springbok::tools {

struct ThroughputConfig {
  int robots = 256;                // robots stepped side by side
  double seconds = 2.0;            // wall-clock budget per thread count (s)
  std::vector<int> threads{1, 2};  // thread counts to measure
  double target_period = 0.02;     // random PD targets resampled every 20 ms of sim time
  double episode_length = 1.0;     // robots are reset to standing after this much sim time (s)
  std::uint64_t seed = 1;
};

struct ThroughputResult {
  int threads = 0;
  std::int64_t steps = 0;        // physics steps taken over all robots
  double wall_seconds = 0.0;
  double steps_per_second = 0.0;
  double steps_per_second_per_thread = 0.0;
};

/// Steps config.robots copies of `model` (in the air; contacts come with the terrain) under PD
/// towards uniformly random targets within the joint limits (at most +-1 rad about the standing
/// pose), for each thread count in config.threads, and returns the rates. Each robot has its own
/// seeded random stream, so what is simulated does not depend on the thread count.
std::vector<ThroughputResult> MeasureThroughput(const engine::Model& model,
                                                const ThroughputConfig& config);

}  // namespace springbok::tools
