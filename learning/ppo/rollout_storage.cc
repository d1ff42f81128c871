#include "learning/ppo/rollout_storage.h"

#include <cmath>

namespace springbok::ppo {

void RolloutStorage::Resize(int steps, int envs, int obs_dim, int privileged_dim, int action_dim) {
  num_steps = steps;
  num_envs = envs;
  step = 0;
  const int n = steps * envs;
  obs.resize(n, obs_dim);
  privileged.resize(n, privileged_dim);
  actions.resize(n, action_dim);
  mu.resize(n, action_dim);
  log_std.resize(action_dim);
  for (nn::Vector* v : {&rewards, &dones, &values, &log_probs, &returns, &advantages}) {
    v->setZero(n);
  }
}

void BootstrapTimeOuts(float gamma, const nn::ConstVectorRef& values,
                       const std::vector<std::uint8_t>& time_outs, nn::VectorRef rewards) {
  for (Eigen::Index e = 0; e < rewards.size(); ++e) {
    if (time_outs[e] != 0) rewards[e] += gamma * values[e];
  }
}

void ComputeReturns(float gamma, float lambda, const nn::ConstVectorRef& last_values,
                    RolloutStorage* s) {
  const int T = s->num_steps, N = s->num_envs;
  for (int e = 0; e < N; ++e) {
    float advantage = 0.0f;
    for (int t = T - 1; t >= 0; --t) {
      const int i = t * N + e;
      const float next_value = t == T - 1 ? last_values[e] : s->values[i + N];
      const float not_done = 1.0f - s->dones[i];
      const float delta = s->rewards[i] + gamma * not_done * next_value - s->values[i];
      advantage = delta + gamma * lambda * not_done * advantage;
      s->returns[i] = advantage + s->values[i];
    }
  }
  s->advantages = s->returns - s->values;
}

void NormalizeAdvantages(RolloutStorage* s) {
  const Eigen::Index n = s->advantages.size();
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) sum += s->advantages[i];
  const double mean = sum / static_cast<double>(n);
  double sq = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double d = s->advantages[i] - mean;
    sq += d * d;
  }
  const double std = std::sqrt(sq / static_cast<double>(n - 1));
  const float m = static_cast<float>(mean);
  const float inv = static_cast<float>(1.0 / (std + 1e-8));
  s->advantages = (s->advantages.array() - m) * inv;
}

}  // namespace springbok::ppo
