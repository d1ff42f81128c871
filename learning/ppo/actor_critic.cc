#include "learning/ppo/actor_critic.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>

namespace springbok::ppo {
namespace {

// Bounds on an architecture, so that a corrupt file or a typo fails here instead of in an
// allocation: any layer at most kMaxWidth wide, and at most kMaxParams parameters in all (the
// teachers have ~0.5 M).
constexpr int kMaxWidth = 1 << 16;
constexpr std::int64_t kMaxParams = std::int64_t{1} << 28;

void CheckPositive(const char* key, int value) {
  if (value < 1 || value > kMaxWidth) {
    throw std::invalid_argument(std::string("actor_critic.") + key + ": must be in [1, " +
                                std::to_string(kMaxWidth) + "], got " + std::to_string(value));
  }
}

void CheckWidths(const char* key, const std::vector<int>& widths) {
  for (size_t i = 0; i < widths.size(); ++i) {
    if (widths[i] < 1 || widths[i] > kMaxWidth) {
      throw std::invalid_argument(std::string("actor_critic.") + key + "[" + std::to_string(i) +
                                  "]: width must be in [1, " + std::to_string(kMaxWidth) +
                                  "], got " + std::to_string(widths[i]));
    }
  }
}

// Weights and biases of an MLP in -> hidden -> out, in 64 bits.
std::int64_t MlpParams(std::int64_t in, const std::vector<int>& hidden, std::int64_t out) {
  std::int64_t n = 0, prev = in;
  for (const int w : hidden) {
    n += (prev + 1) * w;
    prev = w;
  }
  return n + (prev + 1) * out;
}

nn::MlpShape Shape(int in, const std::vector<int>& hidden, int out, nn::Activation act) {
  nn::MlpShape s;
  s.widths.push_back(in);
  s.widths.insert(s.widths.end(), hidden.begin(), hidden.end());
  s.widths.push_back(out);
  s.hidden = act;
  s.output = nn::Activation::kIdentity;
  return s;
}

}  // namespace

void ActorCriticConfig::Validate() const {
  CheckPositive("obs_dim", obs_dim);
  CheckPositive("privileged_dim", privileged_dim);
  CheckPositive("action_dim", action_dim);
  CheckPositive("latent_dim", latent_dim);
  CheckWidths("encoder_hidden", encoder_hidden);
  CheckWidths("actor_hidden", actor_hidden);
  CheckWidths("critic_hidden", critic_hidden);
  const std::int64_t params = MlpParams(privileged_dim, encoder_hidden, latent_dim) +
                              MlpParams(obs_dim + latent_dim, actor_hidden, action_dim) +
                              MlpParams(obs_dim + privileged_dim, critic_hidden, 1) + action_dim;
  if (params > kMaxParams) {
    throw std::invalid_argument("actor_critic: " + std::to_string(params) +
                                " parameters, more than the limit of " +
                                std::to_string(kMaxParams));
  }
  if (!(init_noise_std > 0.0f) || !std::isfinite(init_noise_std)) {
    throw std::invalid_argument("actor_critic.init_noise_std: must be finite and > 0, got " +
                                std::to_string(init_noise_std));
  }
}

ActorCritic MakeActorCritic(const ActorCriticConfig& config, std::uint64_t seed) {
  config.Validate();
  ActorCritic ac;
  ac.config = config;
  const int O = config.obs_dim, P = config.privileged_dim, A = config.action_dim;
  const int Z = config.latent_dim;
  ac.encoder = Shape(P, config.encoder_hidden, Z, config.activation);
  ac.actor = Shape(O + Z, config.actor_hidden, A, config.activation);
  ac.critic = Shape(O + P, config.critic_hidden, 1, config.activation);
  ac.encoder_offset = 0;
  ac.actor_offset = ac.encoder.NumParams();
  ac.critic_offset = ac.actor_offset + ac.actor.NumParams();
  ac.log_std_offset = ac.critic_offset + ac.critic.NumParams();
  ac.num_params = ac.log_std_offset + A;
  ac.theta.resize(ac.num_params);
  std::mt19937_64 rng(seed);
  nn::InitMlp(ac.encoder, &rng, ac.theta.data() + ac.encoder_offset);
  nn::InitMlp(ac.actor, &rng, ac.theta.data() + ac.actor_offset);
  nn::InitMlp(ac.critic, &rng, ac.theta.data() + ac.critic_offset);
  ac.theta.segment(ac.log_std_offset, A).setConstant(std::log(config.init_noise_std));
  ac.obs_normalizer.Reset(O);
  ac.privileged_normalizer.Reset(P);
  return ac;
}

namespace {

// Copies MLP `src` (parameters a) into `dst` (parameters b), whose first layer has the same
// outputs and `in_copied` of its inputs in common (the leading rows of W, which is in x out, row
// major); the other rows are 0.
void CopyMlpWidenedInput(const nn::MlpShape& src, const float* a, const nn::MlpShape& dst, float* b,
                         int in_copied) {
  const nn::DenseShape l0_src = src.Layer(0), l0_dst = dst.Layer(0);
  nn::MatrixMap W(b, l0_dst.in, l0_dst.out);
  W.setZero();
  W.topRows(in_copied) = nn::ConstMatrixMap(a, l0_src.in, l0_src.out).topRows(in_copied);
  std::copy(a + l0_src.in * l0_src.out, a + src.NumParams(), b + l0_dst.in * l0_dst.out);
}

}  // namespace

ActorCritic WidenPrivileged(const ActorCritic& from, int privileged_dim) {
  const int P0 = from.config.privileged_dim, O = from.config.obs_dim;
  if (privileged_dim < P0) {
    throw std::invalid_argument("WidenPrivileged: privileged_dim " +
                                std::to_string(privileged_dim) + " is smaller than the policy's " +
                                std::to_string(P0));
  }
  ActorCriticConfig config = from.config;
  config.privileged_dim = privileged_dim;
  ActorCritic to = MakeActorCritic(config, 0);
  CopyMlpWidenedInput(from.encoder, from.encoder_theta(), to.encoder,
                      to.theta.data() + to.encoder_offset, P0);
  to.theta.segment(to.actor_offset, to.actor.NumParams()) =
      from.theta.segment(from.actor_offset, from.actor.NumParams());
  CopyMlpWidenedInput(from.critic, from.critic_theta(), to.critic,
                      to.theta.data() + to.critic_offset, O + P0);
  to.theta.segment(to.log_std_offset, config.action_dim) = from.log_std();
  to.obs_normalizer = from.obs_normalizer;
  to.privileged_normalizer.Reset(privileged_dim);
  to.privileged_normalizer.mean.head(P0) = from.privileged_normalizer.mean;
  to.privileged_normalizer.var.head(P0) = from.privileged_normalizer.var;
  to.privileged_normalizer.count = from.privileged_normalizer.count;
  to.privileged_normalizer.eps = from.privileged_normalizer.eps;
  return to;
}

ActorCritic WidenLatent(const ActorCritic& from, int latent_dim) {
  const int Z0 = from.config.latent_dim, O = from.config.obs_dim;
  if (latent_dim < Z0) {
    throw std::invalid_argument("WidenLatent: latent_dim " + std::to_string(latent_dim) +
                                " is smaller than the policy's " + std::to_string(Z0));
  }
  ActorCriticConfig config = from.config;
  config.latent_dim = latent_dim;
  ActorCritic to = MakeActorCritic(config, 0);
  // Encoder: every layer but the last as it was; the last one's first Z0 outputs (columns of W,
  // entries of b) as they were, the others keep their fresh initialisation.
  {
    const int last = from.encoder.NumLayers() - 1;
    const float* a = from.encoder_theta();
    float* b = to.theta.data() + to.encoder_offset;
    std::copy(a, a + from.encoder.ParamOffset(last), b);
    const nn::DenseShape l_src = from.encoder.Layer(last), l_dst = to.encoder.Layer(last);
    const float* src = a + from.encoder.ParamOffset(last);
    float* dst = b + to.encoder.ParamOffset(last);
    nn::MatrixMap(dst, l_dst.in, l_dst.out).leftCols(Z0) =
        nn::ConstMatrixMap(src, l_src.in, l_src.out);
    std::copy(src + l_src.in * l_src.out, src + l_src.NumParams(), dst + l_dst.in * l_dst.out);
  }
  // Actor: its first layer reads [o | latent]; the rows of the new latent values are zero.
  CopyMlpWidenedInput(from.actor, from.actor_theta(), to.actor, to.theta.data() + to.actor_offset,
                      O + Z0);
  to.theta.segment(to.critic_offset, to.critic.NumParams()) =
      from.theta.segment(from.critic_offset, from.critic.NumParams());
  to.theta.segment(to.log_std_offset, config.action_dim) = from.log_std();
  to.obs_normalizer = from.obs_normalizer;
  to.privileged_normalizer = from.privileged_normalizer;
  return to;
}

const nn::Matrix& ActorForward(const ActorCritic& ac, const nn::ConstMatrixRef& obs,
                               const nn::ConstMatrixRef& privileged, ActorCriticWorkspace* ws) {
  const int O = ac.config.obs_dim, Z = ac.config.latent_dim;
  const nn::Matrix& latent =
      nn::MlpForward(ac.encoder, ac.encoder_theta(), privileged, &ws->encoder);
  ws->actor_in.resize(obs.rows(), O + Z);
  ws->actor_in.leftCols(O) = obs;
  ws->actor_in.rightCols(Z) = latent;
  return nn::MlpForward(ac.actor, ac.actor_theta(), ws->actor_in, &ws->actor);
}

const nn::Matrix& DeterministicAction(const ActorCritic& ac, const nn::ConstMatrixRef& raw_obs,
                                      const nn::ConstMatrixRef& raw_privileged,
                                      ActorCriticWorkspace* ws) {
  if (!ac.config.normalize_observations) return ActorForward(ac, raw_obs, raw_privileged, ws);
  ws->obs_normalized.resize(raw_obs.rows(), raw_obs.cols());
  ws->privileged_normalized.resize(raw_privileged.rows(), raw_privileged.cols());
  ac.obs_normalizer.Apply(raw_obs, ws->obs_normalized);
  ac.privileged_normalizer.Apply(raw_privileged, ws->privileged_normalized);
  return ActorForward(ac, ws->obs_normalized, ws->privileged_normalized, ws);
}

const nn::Matrix& CriticForward(const ActorCritic& ac, const nn::ConstMatrixRef& obs,
                                const nn::ConstMatrixRef& privileged, ActorCriticWorkspace* ws) {
  const int O = ac.config.obs_dim, P = ac.config.privileged_dim;
  ws->critic_in.resize(obs.rows(), O + P);
  ws->critic_in.leftCols(O) = obs;
  ws->critic_in.rightCols(P) = privileged;
  return nn::MlpForward(ac.critic, ac.critic_theta(), ws->critic_in, &ws->critic);
}

void ActorCriticBackward(const ActorCritic& ac, const nn::ConstMatrixRef& privileged,
                         const nn::ConstMatrixRef& d_mu, const nn::ConstMatrixRef& d_value,
                         ActorCriticWorkspace* ws, nn::Vector* grad) {
  const int O = ac.config.obs_dim, Z = ac.config.latent_dim;
  float* g = grad->data();
  // Actor, with the input gradient of the latent columns only: dlatent = dz_0 W_0[O:, :]^T.
  ws->d_latent.resize(d_mu.rows(), Z);
  nn::MatrixRef d_latent(ws->d_latent);
  nn::MlpBackward(ac.actor, ac.actor_theta(), ws->actor_in, d_mu, &ws->actor, g + ac.actor_offset,
                  &d_latent, O);
  // Encoder, end to end through the actor.
  nn::MlpBackward(ac.encoder, ac.encoder_theta(), privileged, ws->d_latent, &ws->encoder,
                  g + ac.encoder_offset, nullptr);
  nn::MlpBackward(ac.critic, ac.critic_theta(), ws->critic_in, d_value, &ws->critic,
                  g + ac.critic_offset, nullptr);
}

}  // namespace springbok::ppo
