#include "design/objective.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string_view>

#include "learning/env/locomotion_env.h"
#include "learning/env/observation.h"

namespace springbok::design {
namespace {

constexpr int kForwardVelocity = env::kNumMetrics;
constexpr int kForwardError = env::kNumMetrics + 1;
constexpr int kProgress = env::kNumMetrics + 2;
constexpr int kReached = env::kNumMetrics + 3;
constexpr int kNumEvalMetrics = env::kNumMetrics + 4;
constexpr int kFell = 4;  // env::kMetricNames
static_assert(std::string_view(env::kMetricNames[kFell]) == "fell");

std::string DesignText(const robots::CamDesign& d) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), "[qbar %.4g, a %.4g, b %.4g, phi0 %.4g]", d.q_bar, d.a, d.b,
                d.phi0);
  return buf;
}

void Summarise(DesignEvaluation* r) {
  const int n = static_cast<int>(r->episodes.size());
  r->mean.assign(kNumEvalMetrics, 0.0);
  r->std_error.assign(kNumEvalMetrics, 0.0);
  for (int m = 0; m < kNumEvalMetrics; ++m) {
    double sum = 0.0;
    for (const auto& e : r->episodes) sum += e[m];
    const double mean = sum / n;
    double ss = 0.0;
    for (const auto& e : r->episodes) ss += (e[m] - mean) * (e[m] - mean);
    r->mean[m] = mean;
    r->std_error[m] = n > 1 ? std::sqrt(ss / (n - 1) / n) : 0.0;
  }
}

}  // namespace

int EvaluationMetricIndex(const std::string& name) {
  const auto& names = EvaluationMetricNames();
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) throw std::out_of_range("unknown evaluation metric '" + name + "'");
  return static_cast<int>(it - names.begin());
}

void EvaluationConfig::Validate() const {
  if (episodes < 1) {
    throw std::invalid_argument("episodes: must be >= 1, got " + std::to_string(episodes));
  }
  if (!command.allFinite()) throw std::invalid_argument("command: must be finite");
  if (!(command_period >= 0.0)) {
    throw std::invalid_argument("command_period: must be >= 0, got " +
                                std::to_string(command_period));
  }
  if (threads < 0) throw std::invalid_argument("threads: must be >= 0");
}

void CheckDesigns(const env::EnvConfig& task, const std::vector<robots::CamDesign>& designs) {
  for (const robots::CamDesign& d : designs) {
    try {
      robots::CheckCamDesign(task.cam, d, task.design_bounds);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("design " + DesignText(d) +
                                  " is outside the design space: " + e.what());
    }
  }
}

const std::vector<std::string>& EvaluationMetricNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n(env::kMetricNames.begin(), env::kMetricNames.end());
    n.push_back("forward_velocity");
    n.push_back("forward_error");
    n.push_back("progress");
    n.push_back("reached");
    return n;
  }();
  return names;
}

double DesignEvaluation::Mean(const std::string& name) const {
  return mean.at(EvaluationMetricIndex(name));
}
double DesignEvaluation::StdError(const std::string& name) const {
  return std_error.at(EvaluationMetricIndex(name));
}

void CheckPolicyFitsTask(const ppo::ActorCriticConfig& policy, const env::EnvConfig& task,
                         const std::string& policy_name) {
  const int privileged = env::PrivilegedDim(task.observation.height_scan);
  if (policy.obs_dim != env::kObsDim || policy.privileged_dim != privileged ||
      policy.action_dim != env::kActionDim) {
    throw std::invalid_argument(
        policy_name + ": the policy's sizes (obs " + std::to_string(policy.obs_dim) +
        ", privileged " + std::to_string(policy.privileged_dim) + ", action " +
        std::to_string(policy.action_dim) + ") do not match task " + task.task + "'s (" +
        std::to_string(env::kObsDim) + ", " + std::to_string(privileged) + ", " +
        std::to_string(env::kActionDim) + ")");
  }
}

std::vector<DesignEvaluation> EvaluateDesigns(const ppo::ActorCritic& policy,
                                              const env::EnvConfig& task,
                                              const std::vector<robots::CamDesign>& designs,
                                              const EvaluationConfig& config,
                                              const DesignCallback& on_design) {
  config.Validate();
  env::EnvConfig c = task;
  c.num_envs = config.episodes;
  c.threads = config.threads;
  c.randomization.design_mode = "fixed";
  if (config.fixed_command) {
    c.randomization.command_x = {config.command.x(), config.command.x()};
    c.randomization.command_y = {config.command.y(), config.command.y()};
    c.randomization.command_yaw = {config.command.z(), config.command.z()};
  } else if (config.command_period > 0.0) {
    c.randomization.command_resample_s = config.command_period;
  }
  CheckDesigns(c, designs);
  CheckPolicyFitsTask(policy.config, c);
  std::vector<DesignEvaluation> results;
  ppo::ActorCriticWorkspace ws;
  for (const robots::CamDesign& d : designs) {
    c.randomization.fixed_design = d;
    env::LocomotionEnv environment(c);
    const ppo::VecEnvSpec& spec = environment.spec();
    const int N = spec.num_envs;
    ppo::VecEnvOutput out;
    out.Resize(spec);
    environment.Reset(config.seed, &out);
    DesignEvaluation r;
    r.design = d;
    r.episodes.assign(N, std::vector<double>(kNumEvalMetrics, 0.0));
    r.terrain_col.resize(N);
    for (int i = 0; i < N; ++i) r.terrain_col[i] = environment.state(i).tile.col;
    std::vector<char> finished(N, 0);
    std::vector<double> vx_sum(N, 0.0), err_sum(N, 0.0), progress(N, 0.0);
    std::vector<int> steps(N, 0);
    int remaining = N;
    nn::Matrix actions;
    while (remaining > 0) {
      actions = ppo::DeterministicAction(policy, out.obs, out.privileged, &ws);
      environment.Step(actions, &out);
      for (const ppo::EpisodeInfo& info : out.episodes) {
        if (finished[info.env]) continue;
        auto& row = r.episodes[info.env];
        std::copy(info.metrics.begin(), info.metrics.end(), row.begin());
        const int n = std::max(steps[info.env], 1);
        row[kForwardVelocity] = vx_sum[info.env] / n;
        row[kForwardError] = err_sum[info.env] / n;
        row[kProgress] = progress[info.env];
        row[kReached] = row[kFell] == 0.0 && progress[info.env] >= 0.8 ? 1.0 : 0.0;
        finished[info.env] = 1;
        --remaining;
      }
      for (int i = 0; i < N; ++i) {
        if (finished[i] || out.dones[i]) continue;
        const double vx = environment.data(i).v[0];
        vx_sum[i] += vx;
        const env::EnvState& s = environment.state(i);
        err_sum[i] += std::abs(s.command.x() - vx);
        ++steps[i];
        const double moved = (environment.data(i).q.head<2>() - s.spawn.head<2>()).norm();
        progress[i] = s.commanded_distance > 0.0 ? moved / s.commanded_distance : 1.0;
      }
    }
    Summarise(&r);
    if (on_design) on_design(static_cast<int>(results.size()), r);
    results.push_back(std::move(r));
  }
  return results;
}

}  // namespace springbok::design
