#include "learning/ppo/policy_file.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "learning/ppo/checkpoint.h"

namespace springbok::ppo {
namespace {

constexpr const char* kPolicyKind = "springbok.ppo.Policy";
constexpr const char* kRunnerKind = "springbok.ppo.Runner";  // runner.cc

ActorCritic Build(CheckpointReader& r, const ActorCriticConfig& c) {
  try {
    return MakeActorCritic(c, 0);
  } catch (const std::invalid_argument& e) {
    r.Fail(std::string("bad architecture: ") + e.what());
  }
}

}  // namespace

void WriteArchitecture(const ActorCriticConfig& c, CheckpointWriter* w) {
  w->Ints({c.obs_dim, c.privileged_dim, c.action_dim, c.latent_dim, static_cast<int>(c.activation),
           c.normalize_observations ? 1 : 0});
  w->Ints(c.encoder_hidden);
  w->Ints(c.actor_hidden);
  w->Ints(c.critic_hidden);
}

ActorCriticConfig ReadArchitecture(CheckpointReader* r) {
  const std::vector<int> dims = r->Ints("dims");
  if (dims.size() != 6) r->Fail("field 'dims': expected 6 entries");
  ActorCriticConfig c;
  c.obs_dim = dims[0];
  c.privileged_dim = dims[1];
  c.action_dim = dims[2];
  c.latent_dim = dims[3];
  if (dims[4] < 0 || dims[4] > 2) {
    r->Fail("field 'dims': unknown activation " + std::to_string(dims[4]));
  }
  c.activation = static_cast<nn::Activation>(dims[4]);
  c.normalize_observations = dims[5] != 0;
  c.encoder_hidden = r->Ints("encoder_hidden");
  c.actor_hidden = r->Ints("actor_hidden");
  c.critic_hidden = r->Ints("critic_hidden");
  return c;
}

void WriteNormalizers(const ActorCritic& ac, CheckpointWriter* w) {
  for (const RunningNormalizer* n : {&ac.obs_normalizer, &ac.privileged_normalizer}) {
    w->Doubles(n->mean.data(), n->mean.size());
    w->Doubles(n->var.data(), n->var.size());
    w->F64(n->count);
  }
}

void ReadNormalizers(CheckpointReader* r, ActorCritic* ac) {
  for (const bool privileged : {false, true}) {
    RunningNormalizer* n = privileged ? &ac->privileged_normalizer : &ac->obs_normalizer;
    const std::string name = privileged ? "privileged_normalizer" : "obs_normalizer";
    r->Doubles("normalizer.mean", n->mean.data(), n->mean.size());
    r->Doubles("normalizer.var", n->var.data(), n->var.size());
    n->count = r->F64("normalizer.count");
    for (Eigen::Index k = 0; k < n->mean.size(); ++k) {
      if (!std::isfinite(n->mean[k])) {
        r->Fail(name + ".mean[" + std::to_string(k) + "] = " + std::to_string(n->mean[k]) +
                ": not finite");
      }
      if (!(std::isfinite(n->var[k]) && n->var[k] >= 0.0)) {
        r->Fail(name + ".var[" + std::to_string(k) + "] = " + std::to_string(n->var[k]) +
                ": a variance must be finite and non-negative");
      }
    }
    if (!(std::isfinite(n->count) && n->count >= 0.0)) {
      r->Fail(name + ".count = " + std::to_string(n->count) +
              ": a sample count must be finite and non-negative");
    }
  }
}

float ReadLearningRate(CheckpointReader* r) {
  const float lr = r->F32("learning_rate");
  if (!(std::isfinite(lr) && lr > 0.0f)) {
    r->Fail("field 'learning_rate' = " + std::to_string(lr) + ": must be finite and positive");
  }
  return lr;
}

nn::AdamState ReadAdamState(CheckpointReader* r, int num_params) {
  nn::AdamState adam;
  adam.Reset(num_params);
  r->Floats("adam.m", adam.m.data(), adam.m.size());
  r->Floats("adam.v", adam.v.data(), adam.v.size());
  if (!adam.m.allFinite()) r->Fail("field 'adam.m': not finite");
  if (!adam.v.allFinite() || (adam.v.array() < 0.0f).any()) {
    r->Fail("field 'adam.v': not finite and non-negative");
  }
  adam.step = r->I64("adam.step");
  if (adam.step < 0) r->Fail("field 'adam.step' = " + std::to_string(adam.step) + ": negative");
  return adam;
}

void CheckFiniteParameters(const CheckpointReader& r, const ActorCritic& ac) {
  for (int k = 0; k < ac.num_params; ++k) {
    if (!std::isfinite(ac.theta[k])) {
      r.Fail("field 'theta': parameter " + std::to_string(k) + " of " +
             std::to_string(ac.num_params) + " is " + std::to_string(ac.theta[k]));
    }
  }
}

void SavePolicy(const ActorCritic& ac, const std::string& path, const std::string& metadata) {
  const ActorCriticConfig& c = ac.config;
  CheckpointWriter w;
  w.Bytes(kPolicyKind);
  WriteArchitecture(c, &w);
  w.F32(c.init_noise_std);
  w.Floats(ac.theta.data(), ac.num_params);
  WriteNormalizers(ac, &w);
  w.Bytes(metadata);
  WriteCheckpointFile(path, w.payload());
}

LoadedPolicy LoadPolicy(const std::string& path) {
  CheckpointReader r(path, ReadCheckpointFile(path));
  const std::string kind = r.Bytes("kind");
  LoadedPolicy out;
  if (kind == kPolicyKind) {
    ActorCriticConfig c = ReadArchitecture(&r);
    c.init_noise_std = r.F32("init_noise_std");
    out.policy = Build(r, c);
    r.Floats("theta", out.policy.theta.data(), out.policy.num_params);
    CheckFiniteParameters(r, out.policy);
    ReadNormalizers(&r, &out.policy);
    out.metadata = r.Bytes("metadata");
    r.ExpectEnd();
  } else if (kind == kRunnerKind) {
    // Runner::SaveCheckpoint's layout up to the normalisers; the rest (RNG, env) is not needed.
    const ActorCriticConfig c = ReadArchitecture(&r);
    out.policy = Build(r, c);
    r.Ints("rollout");
    out.iteration = static_cast<int>(r.I64("iteration"));
    r.I64("total_steps");
    OptimizerState optimizer;
    optimizer.learning_rate = ReadLearningRate(&r);
    r.Floats("theta", out.policy.theta.data(), out.policy.num_params);
    CheckFiniteParameters(r, out.policy);
    optimizer.adam = ReadAdamState(&r, out.policy.num_params);
    ReadNormalizers(&r, &out.policy);
    out.optimizer = std::move(optimizer);
  } else {
    r.Fail("not a policy or PPO runner checkpoint (kind '" + kind + "')");
  }
  return out;
}

}  // namespace springbok::ppo
