#include "learning/ppo/runner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "learning/nn/gaussian.h"
#include "learning/ppo/checkpoint.h"
#include "learning/ppo/policy_file.h"

namespace springbok::ppo {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kCheckpointKind = "springbok.ppo.Runner";

void CheckDim(const char* key, int config_value, const char* env_what, int env_value) {
  if (config_value != env_value) {
    throw std::invalid_argument(std::string("actor_critic.") + key + " = " +
                                std::to_string(config_value) + ", but the environment's " +
                                env_what + " has " + std::to_string(env_value) + " entries");
  }
}

double Mean(const std::deque<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

std::string FormatDuration(double seconds) {
  const long s = std::lround(std::max(0.0, seconds));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}

std::string FormatWidths(const std::vector<int>& w) {
  std::string s = "[";
  for (size_t i = 0; i < w.size(); ++i) s += (i ? ", " : "") + std::to_string(w[i]);
  return s + "]";
}

}  // namespace

void RunnerConfig::Validate() const {
  if (num_steps_per_env < 1) {
    throw std::invalid_argument("runner.num_steps_per_env: must be >= 1, got " +
                                std::to_string(num_steps_per_env));
  }
  if (save_interval < 0) {
    throw std::invalid_argument("runner.save_interval: must be >= 0, got " +
                                std::to_string(save_interval));
  }
  if (episode_window < 1) {
    throw std::invalid_argument("runner.episode_window: must be >= 1, got " +
                                std::to_string(episode_window));
  }
}

Runner::Runner(VecEnv* env, const ActorCriticConfig& ac_config, const PpoConfig& ppo_config,
               const RunnerConfig& config)
    : env_(env), spec_(env->spec()), ppo_config_(ppo_config), config_(config) {
  config_.Validate();
  ppo_config_.Validate();
  ac_config.Validate();
  CheckDim("obs_dim", ac_config.obs_dim, "observation", spec_.obs_dim);
  CheckDim("privileged_dim", ac_config.privileged_dim, "privileged observation",
           spec_.privileged_dim);
  CheckDim("action_dim", ac_config.action_dim, "action", spec_.action_dim);
  const int N = spec_.num_envs;
  const int samples = N * config_.num_steps_per_env;
  if (samples < ppo_config_.num_mini_batches) {
    throw std::invalid_argument(
        "ppo.num_mini_batches = " + std::to_string(ppo_config_.num_mini_batches) + " exceeds the " +
        std::to_string(samples) + " samples of one rollout");
  }
  rng_.seed(config_.seed);
  ac_ = MakeActorCritic(ac_config, rng_());
  CapActionStd(ppo_config_, &ac_);
  adam_.Reset(ac_.num_params);
  lr_ = ppo_config_.learning_rate;
  storage_.Resize(config_.num_steps_per_env, N, spec_.obs_dim, spec_.privileged_dim,
                  spec_.action_dim);
  actions_.resize(N, spec_.action_dim);
  log_probs_.resize(N);
  episode_return_.assign(N, 0.0);
  episode_length_.assign(N, 0);
  env_out_.Resize(spec_);
  env_->Reset(config_.seed, &env_out_);
  Observe();
}

void Runner::InitializePolicy(const ActorCritic& policy, const OptimizerState* optimizer) {
  const ActorCriticConfig &a = ac_.config, &b = policy.config;
  auto check = [](const char* key, const std::vector<int>& want, const std::vector<int>& got) {
    if (want != got) {
      throw std::invalid_argument(std::string("initial policy: actor_critic.") + key + " is " +
                                  FormatWidths(got) + " but " + FormatWidths(want) +
                                  " in this run's configuration");
    }
  };
  check("[obs_dim, privileged_dim, action_dim, latent_dim, activation, normalize_observations]",
        {a.obs_dim, a.privileged_dim, a.action_dim, a.latent_dim, static_cast<int>(a.activation),
         a.normalize_observations ? 1 : 0},
        {b.obs_dim, b.privileged_dim, b.action_dim, b.latent_dim, static_cast<int>(b.activation),
         b.normalize_observations ? 1 : 0});
  check("encoder_hidden", a.encoder_hidden, b.encoder_hidden);
  check("actor_hidden", a.actor_hidden, b.actor_hidden);
  check("critic_hidden", a.critic_hidden, b.critic_hidden);
  if (optimizer != nullptr && (optimizer->adam.m.size() != policy.num_params ||
                               optimizer->adam.v.size() != policy.num_params)) {
    throw std::invalid_argument("initial policy: its Adam state has " +
                                std::to_string(optimizer->adam.m.size()) + " moments for " +
                                std::to_string(policy.num_params) + " parameters");
  }
  const PpoConfig& o = ppo_config_;
  if (optimizer != nullptr) {
    adam_ = optimizer->adam;
    lr_ =
        o.adaptive_lr ? std::clamp(optimizer->learning_rate, o.min_lr, o.max_lr) : o.learning_rate;
  } else {
    adam_.Reset(ac_.num_params);
    lr_ = o.adaptive_lr ? o.min_lr : o.learning_rate;
  }
  ac_.theta = policy.theta;
  CapActionStd(ppo_config_, &ac_);
  ac_.obs_normalizer = policy.obs_normalizer;
  ac_.privileged_normalizer = policy.privileged_normalizer;
  if (ac_.config.normalize_observations) {  // the current observations, with the new statistics
    ac_.obs_normalizer.Apply(env_out_.obs, obs_);
    ac_.privileged_normalizer.Apply(env_out_.privileged, privileged_);
  }
}

void Runner::Observe() {
  if (ac_.config.normalize_observations) {
    ac_.obs_normalizer.Update(env_out_.obs);
    ac_.privileged_normalizer.Update(env_out_.privileged);
    obs_.resize(env_out_.obs.rows(), env_out_.obs.cols());
    privileged_.resize(env_out_.privileged.rows(), env_out_.privileged.cols());
    ac_.obs_normalizer.Apply(env_out_.obs, obs_);
    ac_.privileged_normalizer.Apply(env_out_.privileged, privileged_);
  } else {
    obs_ = env_out_.obs;
    privileged_ = env_out_.privileged;
  }
}

void Runner::Collect(std::vector<double>* metric_sums, std::vector<int>* metric_counts) {
  const int N = spec_.num_envs;
  storage_.step = 0;
  storage_.log_std = ac_.log_std();
  for (int t = 0; t < config_.num_steps_per_env; ++t) {
    const int row = t * N;
    const nn::Matrix& mu = ActorForward(ac_, obs_, privileged_, &act_ws_);
    nn::GaussianSample(mu, ac_.log_std(), &rng_, actions_);
    nn::GaussianLogProb(mu, ac_.log_std(), actions_, log_probs_);
    storage_.mu.middleRows(row, N) = mu;
    storage_.values.segment(row, N) = CriticForward(ac_, obs_, privileged_, &act_ws_).col(0);
    storage_.obs.middleRows(row, N) = obs_;
    storage_.privileged.middleRows(row, N) = privileged_;
    storage_.actions.middleRows(row, N) = actions_;
    storage_.log_probs.segment(row, N) = log_probs_;

    env_->Step(actions_, &env_out_);

    auto rewards = storage_.rewards.segment(row, N);
    rewards = env_out_.rewards;
    BootstrapTimeOuts(ppo_config_.gamma, storage_.values.segment(row, N), env_out_.time_outs,
                      rewards);
    for (int e = 0; e < N; ++e) {
      storage_.dones[row + e] = env_out_.dones[e] != 0 ? 1.0f : 0.0f;
      episode_return_[e] += env_out_.rewards[e];
      episode_length_[e] += 1;
      if (env_out_.dones[e] != 0) {
        window_returns_.push_back(episode_return_[e]);
        window_lengths_.push_back(episode_length_[e]);
        if (static_cast<int>(window_returns_.size()) > config_.episode_window) {
          window_returns_.pop_front();
          window_lengths_.pop_front();
        }
        episode_return_[e] = 0.0;
        episode_length_[e] = 0;
      }
    }
    for (const EpisodeInfo& info : env_out_.episodes) {
      for (size_t k = 0; k < info.metrics.size() && k < metric_sums->size(); ++k) {
        (*metric_sums)[k] += info.metrics[k];
        (*metric_counts)[k] += 1;
      }
    }
    Observe();
    storage_.step = t + 1;
  }
  total_steps_ += static_cast<std::int64_t>(N) * config_.num_steps_per_env;
  const nn::Matrix& last_values = CriticForward(ac_, obs_, privileged_, &act_ws_);
  ComputeReturns(ppo_config_.gamma, ppo_config_.lambda, last_values.col(0), &storage_);
  NormalizeAdvantages(&storage_);
}

int Runner::Learn(int num_iterations, const std::atomic<bool>* stop) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const int M = static_cast<int>(spec_.metric_names.size());
  int done = 0;
  for (int k = 0; k < num_iterations; ++k) {
    if (stop != nullptr && stop->load()) break;
    const auto t0 = Clock::now();
    std::vector<double> metric_sums(M, 0.0);
    std::vector<int> metric_counts(M, 0);
    Collect(&metric_sums, &metric_counts);
    const auto t1 = Clock::now();
    IterationLog log;
    log.update = PpoUpdate(ppo_config_, storage_, &ac_, &adam_, &lr_, &rng_, &ppo_ws_);
    // A diverged update (a non-finite loss, e.g. from a NaN reward weight) is not trained on or
    // saved: the run stops with the last checkpoint as it was.
    if (!std::isfinite(log.update.value) || !std::isfinite(log.update.surrogate) ||
        !ac_.theta.allFinite()) {
      throw std::runtime_error("PPO update of iteration " + std::to_string(iteration_ + 1) +
                               " is not finite (value loss " + std::to_string(log.update.value) +
                               ", surrogate " + std::to_string(log.update.surrogate) +
                               "); stopped without saving it");
    }
    const auto t2 = Clock::now();
    ++iteration_;
    log.iteration = iteration_;
    log.total_steps = total_steps_;
    log.collect_seconds = std::chrono::duration<double>(t1 - t0).count();
    log.update_seconds = std::chrono::duration<double>(t2 - t1).count();
    log.samples_per_second = storage_.size() / (log.collect_seconds + log.update_seconds);
    log.mean_reward = Mean(window_returns_);
    log.mean_episode_length = Mean(window_lengths_);
    log.learning_rate = lr_;
    log.action_std = ac_.log_std().array().exp().mean();
    const double elapsed = std::chrono::duration<double>(t2 - start).count();
    log.eta_seconds = elapsed / (k + 1) * (num_iterations - k - 1);
    log.metrics.resize(M);
    for (int m = 0; m < M; ++m) {
      log.metrics[m] = metric_counts[m] > 0 ? metric_sums[m] / metric_counts[m] : kNaN;
    }
    WriteLog(log, num_iterations - k - 1);
    history_.push_back(log);
    ++done;
    if (!config_.log_dir.empty() && config_.save_interval > 0 &&
        iteration_ % config_.save_interval == 0) {
      SaveRunFiles();
    }
  }
  if (!config_.log_dir.empty() && done > 0 &&
      (config_.save_interval == 0 || iteration_ % config_.save_interval != 0)) {
    SaveRunFiles();
  }
  return done;
}

void Runner::SaveRunFiles() const {
  SaveCheckpoint(config_.log_dir + "/model_" + std::to_string(iteration_) + ".ckpt");
  SavePolicy(ac_, config_.log_dir + "/policy.bin", config_.policy_metadata);
}

namespace {

// The progress log's header row for these metric columns.
std::string LogHeader(const std::vector<std::string>& metric_names) {
  std::string header =
      "iteration,total_steps,samples_per_second,collect_seconds,update_seconds,"
      "mean_reward,mean_episode_length,value_loss,surrogate_loss,entropy,kl,"
      "learning_rate,action_std,grad_norm,eta_seconds";
  for (const std::string& name : metric_names) header += ',' + name;
  return header;
}

// Reads one line without its '\r' (a log copied through Windows); false at the end.
bool GetLine(std::istream& in, std::string* line) {
  if (!std::getline(in, *line)) return false;
  if (!line->empty() && line->back() == '\r') line->pop_back();
  return true;
}

// Throws, naming the file and the first differing column, unless the log at `path` is missing,
// empty, or has `header` (the columns this run logs).
void CheckLogHeader(const std::string& path, const std::string& header) {
  std::ifstream in(path);
  std::string line;
  if (!in || !GetLine(in, &line) || line == header) return;
  std::istringstream have(line), want(header);
  std::string a, b;
  int column = 1;
  while (std::getline(have, a, ',') && std::getline(want, b, ',') && a == b) ++column;
  throw std::runtime_error(path + ": not this run's progress log (column " +
                           std::to_string(column) + " is '" + a + "', this run logs '" + b +
                           "'); move it away to resume");
}

// A resumed run's log: keeps the header and the complete rows of the iterations before
// `iteration`, the one about to be logged. A run stopped after its last checkpoint logged
// iterations that are now run again, and one killed mid-write may have left half a row; both
// would otherwise stay in the file. The file is replaced whole (written beside it, renamed).
void KeepLoggedRowsBefore(const std::string& path, const std::string& header, int iteration) {
  CheckLogHeader(path, header);
  std::ifstream in(path);
  std::string line;
  GetLine(in, &line);
  std::string kept = header + '\n';
  while (GetLine(in, &line)) {
    if (in.eof()) break;  // no newline: a row cut short
    char* end = nullptr;
    const long logged = std::strtol(line.c_str(), &end, 10);
    if (end == line.c_str() || *end != ',' || logged >= iteration) continue;  // garbled or later
    kept += line + '\n';
  }
  in.close();
  const std::string tmp = path + ".tmp";
  std::error_code ec;
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << kept;
    out.flush();
    if (!out) {
      std::filesystem::remove(tmp, ec);
      throw std::runtime_error("runner.log_dir: cannot write '" + tmp + "'");
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("runner.log_dir: cannot replace '" + path + "'");
  }
}

}  // namespace

void Runner::WriteLog(const IterationLog& log, int remaining) {
  if (config_.print_progress) {
    std::printf(
        "it %6d  steps %10lld  %9.0f samples/s  reward %10.4g  ep len %7.1f  kl %8.5f  "
        "lr %.2e  value %9.4g  std %.3f  ETA %s (%d it)\n",
        log.iteration, static_cast<long long>(log.total_steps), log.samples_per_second,
        log.mean_reward, log.mean_episode_length, log.update.kl, log.learning_rate,
        log.update.value, log.action_std, FormatDuration(log.eta_seconds).c_str(), remaining);
    std::fflush(stdout);
  }
  if (config_.log_dir.empty()) return;
  if (!csv_.is_open()) {
    std::filesystem::create_directories(config_.log_dir);
    const std::string path = config_.log_dir + "/progress.csv";
    const std::string header = LogHeader(spec_.metric_names);
    const bool fresh = !std::filesystem::exists(path) || std::filesystem::file_size(path) == 0 ||
                       log.iteration == 1;
    if (!fresh) KeepLoggedRowsBefore(path, header, log.iteration);
    csv_.open(path, fresh ? std::ios::trunc : std::ios::app);
    if (!csv_) throw std::runtime_error("runner.log_dir: cannot write '" + path + "'");
    if (fresh) csv_ << header << '\n';
  }
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%d,%lld,%.6g,%.6g,%.6g,%.8g,%.8g,%.8g,%.8g,%.8g,%.8g,%.8g,%.8g,%.8g,%.6g",
                log.iteration, static_cast<long long>(log.total_steps), log.samples_per_second,
                log.collect_seconds, log.update_seconds, log.mean_reward, log.mean_episode_length,
                log.update.value, log.update.surrogate, log.update.entropy, log.update.kl,
                log.learning_rate, log.action_std, log.update.grad_norm, log.eta_seconds);
  csv_ << buf;
  for (double m : log.metrics) csv_ << ',' << m;
  csv_ << '\n' << std::flush;
}

void Runner::SaveCheckpoint(const std::string& path) const {
  CheckpointWriter w;
  const ActorCriticConfig& c = ac_.config;
  w.Bytes(kCheckpointKind);
  WriteArchitecture(c, &w);
  w.Ints({spec_.num_envs, config_.num_steps_per_env});
  w.I64(iteration_);
  w.I64(total_steps_);
  w.F32(lr_);
  w.Floats(ac_.theta.data(), ac_.num_params);
  w.Floats(adam_.m.data(), adam_.m.size());
  w.Floats(adam_.v.data(), adam_.v.size());
  w.I64(adam_.step);
  WriteNormalizers(ac_, &w);
  w.Rng(rng_);
  w.Floats(obs_.data(), obs_.size());
  w.Floats(privileged_.data(), privileged_.size());
  w.Doubles(episode_return_.data(), static_cast<std::int64_t>(episode_return_.size()));
  w.Ints(episode_length_);
  const std::vector<double> returns(window_returns_.begin(), window_returns_.end());
  const std::vector<double> lengths(window_lengths_.begin(), window_lengths_.end());
  w.I64(static_cast<std::int64_t>(returns.size()));
  w.Doubles(returns.data(), static_cast<std::int64_t>(returns.size()));
  w.Doubles(lengths.data(), static_cast<std::int64_t>(lengths.size()));
  std::string env_state;
  env_->SaveState(&env_state);
  w.Bytes(env_state);
  if (!config_.log_dir.empty()) std::filesystem::create_directories(config_.log_dir);
  WriteCheckpointFile(path, w.payload());
}

void Runner::LoadCheckpoint(const std::string& path) {
  CheckpointReader r(path, ReadCheckpointFile(path));
  if (r.Bytes("kind") != kCheckpointKind) r.Fail("not a PPO runner checkpoint");
  const ActorCriticConfig& c = ac_.config;
  auto expect = [&](const char* key, const std::vector<int>& want, const std::vector<int>& got) {
    if (want != got) {
      r.Fail(std::string(key) + " is " + FormatWidths(got) + " in the file but " +
             FormatWidths(want) + " in this run's configuration");
    }
  };
  expect(
      "actor_critic [obs_dim, privileged_dim, action_dim, latent_dim, activation, "
      "normalize_observations]",
      {c.obs_dim, c.privileged_dim, c.action_dim, c.latent_dim, static_cast<int>(c.activation),
       c.normalize_observations ? 1 : 0},
      r.Ints("dims"));
  expect("actor_critic.encoder_hidden", c.encoder_hidden, r.Ints("encoder_hidden"));
  expect("actor_critic.actor_hidden", c.actor_hidden, r.Ints("actor_hidden"));
  expect("actor_critic.critic_hidden", c.critic_hidden, r.Ints("critic_hidden"));
  expect("[num_envs, runner.num_steps_per_env]", {spec_.num_envs, config_.num_steps_per_env},
         r.Ints("rollout"));
  // Read everything into copies; commit only when all of it (and the env) loaded.
  const int iteration = static_cast<int>(r.I64("iteration"));
  const std::int64_t total_steps = r.I64("total_steps");
  const float lr = ReadLearningRate(&r);
  ActorCritic ac = ac_;
  r.Floats("theta", ac.theta.data(), ac.num_params);
  CheckFiniteParameters(r, ac);
  nn::AdamState adam = ReadAdamState(&r, ac.num_params);
  ReadNormalizers(&r, &ac);
  std::mt19937_64 rng;
  r.Rng("rng", &rng);
  nn::Matrix obs = obs_, privileged = privileged_;
  r.Floats("obs", obs.data(), obs.size());
  r.Floats("privileged", privileged.data(), privileged.size());
  std::vector<double> episode_return(episode_return_.size());
  r.Doubles("episode_return", episode_return.data(),
            static_cast<std::int64_t>(episode_return.size()));
  const std::vector<int> episode_length = r.Ints("episode_length");
  if (episode_length.size() != episode_length_.size()) r.Fail("field 'episode_length': bad size");
  const std::int64_t window = r.I64("window.size");
  if (window < 0 || window > config_.episode_window) r.Fail("field 'window.size': bad size");
  std::vector<double> returns(window), lengths(window);
  r.Doubles("window.returns", returns.data(), window);
  r.Doubles("window.lengths", lengths.data(), window);
  const std::string env_state = r.Bytes("env_state");
  r.ExpectEnd();
  // The log the resumed run appends to must have its columns (checked before anything of the
  // run is written; Learn then drops the rows after the checkpoint).
  if (!config_.log_dir.empty()) {
    CheckLogHeader(config_.log_dir + "/progress.csv", LogHeader(spec_.metric_names));
  }
  env_->LoadState(env_state);

  iteration_ = iteration;
  total_steps_ = total_steps;
  lr_ = lr;
  ac_ = std::move(ac);
  adam_ = std::move(adam);
  rng_ = rng;
  obs_ = std::move(obs);
  privileged_ = std::move(privileged);
  episode_return_ = std::move(episode_return);
  episode_length_ = episode_length;
  window_returns_.assign(returns.begin(), returns.end());
  window_lengths_.assign(lengths.begin(), lengths.end());
}

}  // namespace springbok::ppo
