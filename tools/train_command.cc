#include "tools/train_command.h"

#include <yaml-cpp/yaml.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <variant>

#include "learning/env/locomotion_env.h"
#include "learning/ppo/policy_file.h"
#include "terrains/atomic_file.h"
#include "tools/eval_command.h"

namespace springbok::tools {
namespace {

namespace fs = std::filesystem;

// The training keys bound to the fields of one TrainConfig: the single list that parsing,
// printing and --list-keys share.
struct Activation {
  nn::Activation* a;
};
using FieldPtr = std::variant<int*, float*, bool*, std::uint64_t*, std::vector<int>*, Activation>;
struct Field {
  const char* key;
  FieldPtr ptr;
  const char* doc;
};

std::vector<Field> Fields(TrainConfig* c) {
  auto& p = c->policy;
  auto& o = c->ppo;
  auto& r = c->runner;
  return {
      {"train.iterations", &c->iterations, "PPO iterations in total"},
      {"policy.latent_dim", &p.latent_dim, "encoder output size Z"},
      {"policy.encoder_hidden", &p.encoder_hidden, "encoder hidden widths"},
      {"policy.actor_hidden", &p.actor_hidden, "actor hidden widths"},
      {"policy.critic_hidden", &p.critic_hidden, "critic hidden widths"},
      {"policy.activation", Activation{&p.activation}, "hidden activation (elu, tanh, identity)"},
      {"policy.init_noise_std", &p.init_noise_std, "initial action std"},
      {"policy.normalize_observations", &p.normalize_observations, "running normalisers"},
      {"ppo.gamma", &o.gamma, "discount"},
      {"ppo.lambda", &o.lambda, "GAE lambda"},
      {"ppo.clip_param", &o.clip_param, "ratio and value clip epsilon"},
      {"ppo.use_clipped_value_loss", &o.use_clipped_value_loss, "clip the value loss"},
      {"ppo.value_loss_coef", &o.value_loss_coef, "c_1"},
      {"ppo.entropy_coef", &o.entropy_coef, "c_2"},
      {"ppo.num_learning_epochs", &o.num_learning_epochs, "epochs per update"},
      {"ppo.num_mini_batches", &o.num_mini_batches, "minibatches per epoch"},
      {"ppo.learning_rate", &o.learning_rate, "initial Adam learning rate"},
      {"ppo.adaptive_lr", &o.adaptive_lr, "adaptive-KL learning-rate schedule"},
      {"ppo.desired_kl", &o.desired_kl, "target KL per minibatch"},
      {"ppo.max_grad_norm", &o.max_grad_norm, "gradient norm clip"},
      {"ppo.max_action_std", &o.max_action_std, "cap on each action's sigma (0: none)"},
      {"runner.num_steps_per_env", &r.num_steps_per_env, "steps per environment per iteration"},
      {"runner.save_interval", &r.save_interval, "checkpoint every this many iterations"},
      {"runner.seed", &r.seed, "seed of the learner and the environments"},
  };
}

std::string ValueString(const FieldPtr& p) {
  struct Visitor {
    std::string operator()(int* x) const { return std::to_string(*x); }
    std::string operator()(float* x) const {
      std::ostringstream s;
      s.precision(9);
      s << *x;
      return s.str();
    }
    std::string operator()(bool* x) const { return *x ? "true" : "false"; }
    std::string operator()(std::uint64_t* x) const { return std::to_string(*x); }
    std::string operator()(std::vector<int>* x) const {
      std::string s = "[";
      for (std::size_t i = 0; i < x->size(); ++i) s += (i ? ", " : "") + std::to_string((*x)[i]);
      return s + "]";
    }
    std::string operator()(Activation x) const { return std::string(nn::ActivationName(*x.a)); }
  };
  return std::visit(Visitor{}, p);
}

std::string NodeText(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

[[noreturn]] void Fail(const std::string& source, const std::string& key, const std::string& value,
                       const std::string& why) {
  throw env::ConfigError(source + ": key '" + key + "' = " + value + ": " + why);
}

template <typename T>
T As(const YAML::Node& n, const std::string& source, const std::string& key, const char* type) {
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    Fail(source, key, NodeText(n), std::string("expected ") + type);
  }
}

void Assign(const Field& f, const YAML::Node& n, const std::string& source) {
  const std::string key = f.key;
  struct Visitor {
    const YAML::Node& n;
    const std::string& source;
    const std::string& key;
    void operator()(int* x) const { *x = As<int>(n, source, key, "an integer"); }
    void operator()(float* x) const {
      *x = As<float>(n, source, key, "a number");
      if (!std::isfinite(*x)) Fail(source, key, NodeText(n), "expected a finite number");
    }
    void operator()(bool* x) const { *x = As<bool>(n, source, key, "true or false"); }
    void operator()(std::uint64_t* x) const {
      *x = As<std::uint64_t>(n, source, key, "a non-negative integer");
    }
    void operator()(std::vector<int>* x) const {
      if (!n.IsSequence()) Fail(source, key, NodeText(n), "expected a list of integers");
      x->clear();
      for (const auto& e : n) x->push_back(As<int>(e, source, key, "a list of integers"));
    }
    void operator()(Activation x) const {
      try {
        *x.a = nn::ParseActivation(As<std::string>(n, source, key, "a name"), key);
      } catch (const std::invalid_argument& e) {
        Fail(source, key, NodeText(n), e.what());
      }
    }
  };
  std::visit(Visitor{n, source, key}, f.ptr);
}

bool IsTrainingSection(const std::string& key) {
  for (const char* s : {"train", "policy", "ppo", "runner"}) {
    const std::string p = s;
    if (key == p || key.rfind(p + ".", 0) == 0) return true;
  }
  return false;
}

// Moves the training keys of `node` (under `prefix`) into `out` as dotted keys; what is left in
// `rest` goes to the environment's parser.
void SplitKeys(const YAML::Node& node, const std::string& prefix, const std::string& source,
               std::vector<std::pair<std::string, YAML::Node>>* out, YAML::Node* rest) {
  for (const auto& kv : node) {
    const std::string key = prefix + As<std::string>(kv.first, source, prefix + "?", "a key");
    if (IsTrainingSection(key)) {
      if (kv.second.IsMap()) {
        YAML::Node unused;
        SplitKeys(kv.second, key + ".", source, out, &unused);
      } else {
        out->emplace_back(key, kv.second);
      }
    } else {
      (*rest)[key] = kv.second;
    }
  }
}

void ValidateTraining(const TrainConfig& c, const std::string& source) {
  if (c.iterations < 1) {
    Fail(source, "train.iterations", std::to_string(c.iterations), "must be >= 1");
  }
  try {
    c.policy.Validate();
    c.ppo.Validate();
    c.runner.Validate();
  } catch (const std::invalid_argument& e) {
    throw env::ConfigError(source + ": " + e.what());
  }
}

std::atomic<bool> g_stop{false};

extern "C" void OnInterrupt(int) {
  g_stop.store(true);
  std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C kills at once
}

// The last model_<it>.ckpt of a run directory, or "" if there is none.
std::string LastCheckpoint(const std::string& dir, int* iteration) {
  // (At most nine digits: an iteration count fits an int; other names are not checkpoints.)
  static const std::regex name(R"(model_(\d{1,9})\.ckpt)");
  std::string best;
  *iteration = -1;
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string file = entry.path().filename().string();
    if (!std::regex_match(file, m, name)) continue;
    const int it = std::stoi(m[1]);
    if (it > *iteration) {
      *iteration = it;
      best = entry.path().string();
    }
  }
  return best;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw env::ConfigError(path + ": cannot open the config file");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TrainConfig DefaultTrainConfig(const std::string& task) {
  TrainConfig c;
  c.env = env::TaskConfig(task);
  c.env.num_envs = 1024;
  c.runner.num_steps_per_env = 24;
  c.runner.save_interval = 50;
  c.iterations = 1500;
  return c;
}

TrainConfig ParseTrainConfig(const std::string& yaml, const std::string& source,
                             const TrainConfig& base) {
  env::CheckConfigYaml(yaml, source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw env::ConfigError(source + ": not valid YAML: " + e.what());
  }
  TrainConfig c = base;
  if (root.IsNull()) {
    ValidateTraining(c, source);
    return c;
  }
  if (!root.IsMap()) throw env::ConfigError(source + ": expected a mapping of keys at the top");
  if (root["task"]) {
    const std::string task = As<std::string>(root["task"], source, "task", "a string");
    if (task != base.env.task) {
      try {
        const TrainConfig preset = DefaultTrainConfig(task);
        c.env = preset.env;
      } catch (const env::ConfigError& e) {
        Fail(source, "task", task, e.what());
      }
    }
  }
  std::vector<std::pair<std::string, YAML::Node>> training;
  YAML::Node rest(YAML::NodeType::Map);
  SplitKeys(root, "", source, &training, &rest);
  std::vector<Field> fields = Fields(&c);
  for (const auto& [key, node] : training) {
    const Field* field = nullptr;
    for (const Field& f : fields) {
      if (key == f.key) field = &f;
    }
    if (field == nullptr) {
      Fail(source, key, NodeText(node), "unknown key (springbok train --list-keys lists them)");
    }
    Assign(*field, node, source);
  }
  rest.remove("task");  // already applied above, to the training defaults of the task
  c.env = env::ParseEnvConfig(NodeText(rest), source, c.env);
  ValidateTraining(c, source);
  return c;
}

TrainConfig LoadTrainConfig(const std::string& path, const TrainConfig& base) {
  return ParseTrainConfig(ReadFile(path), path, base);
}

std::string ToYaml(const TrainConfig& config) {
  TrainConfig c = config;
  std::string out = env::ToYaml(c.env);
  for (const Field& f : Fields(&c)) out += std::string(f.key) + ": " + ValueString(f.ptr) + "\n";
  return out;
}

std::vector<env::ConfigFieldInfo> TrainFieldTable() {
  TrainConfig c = DefaultTrainConfig("flat");
  std::vector<env::ConfigFieldInfo> out;
  for (const Field& f : Fields(&c)) out.push_back({f.key, ValueString(f.ptr), f.doc});
  return out;
}

std::string ShippedTeacher(const std::string& task) {
  const std::string path = std::string(SPRINGBOK_POLICY_DIR) + "/" + task + "_teacher.bin";
  return fs::exists(path) ? path : std::string();
}

namespace {

// The closing evaluation of a run: baseline and first-principles designs at 1 m/s.
// Evaluates `policy` on its own task for the baseline and first-principles designs into
// <out>/eval_*; `robot` (a URDF) replaces the policy's training robot when not empty.
int EvaluateRun(const std::string& policy, const std::string& out, int episodes, int threads,
                const std::string& robot = "") {
  EvalOptions e;
  e.policy = policy;
  e.robot = robot;
  e.designs = {"baseline", "first-principles"};
  e.episodes = episodes;
  e.threads = std::max(threads, 0);
  e.out = out + "/eval";
  return RunEval(e);
}

}  // namespace

CLI::App* AddTrainCommand(CLI::App& app, TrainOptions* o) {
  CLI::App* cmd = app.add_subcommand(
      "train", "train the design-conditioned teacher with PPO on a locomotion task");
  cmd->add_option("--task", o->task,
                  "task preset: standing, payload, stairs, flat (the default), rough; with "
                  "--resume, the run's own");
  cmd->add_option("--config", o->config_file, "YAML overrides (see --list-keys)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "run directory (config, log, checkpoints, policy)");
  cmd->add_flag("--resume", o->resume, "continue the run in --out from its last checkpoint");
  cmd->add_option("--iterations", o->iterations, "overrides train.iterations")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--envs", o->envs, "overrides num_envs")->check(CLI::PositiveNumber);
  cmd->add_option("--threads", o->threads, "overrides threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", o->seed, "overrides runner.seed")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--quiet", o->quiet, "no per-iteration progress lines");
  cmd->add_flag("--list-keys", o->list_keys, "print every configuration key and exit");
  cmd->add_option("--eval-episodes", o->eval_episodes,
                  "episodes per design of the closing evaluation (0: none)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--init", o->init,
                  "start from this policy's weights (policy.bin or model_<it>.ckpt; same "
                  "architecture, or fewer privileged features: a flat teacher can start a "
                  "height-scan run); a checkpoint's Adam state and learning rate too")
      ->check(CLI::ExistingFile);
  cmd->add_option("--robot", o->robot,
                  "robot URDF file (default: the configuration's robot key, the built-in ANYmal C)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--shipped", o->shipped,
                "skip training: evaluate the teacher shipped for --task (policies/)");
  return cmd;
}

int RunTrain(const TrainOptions& o) {
  if (o.list_keys) {
    for (const auto& f : env::ConfigFieldTable()) {
      std::printf("%-34s %-28s %s\n", f.key.c_str(), f.default_value.c_str(), f.doc.c_str());
    }
    for (const auto& f : TrainFieldTable()) {
      std::printf("%-34s %-28s %s\n", f.key.c_str(), f.default_value.c_str(), f.doc.c_str());
    }
    return 0;
  }
  if (o.out.empty()) throw std::invalid_argument("train: --out <run directory> is required");
  // The preset named, or flat; with --resume, the run's own.
  const std::string task = o.task.empty() ? "flat" : o.task;
  if (o.shipped) {
    DefaultTrainConfig(task);  // an unknown task name is reported as such
    const std::string teacher = ShippedTeacher(task);
    if (teacher.empty()) {
      throw std::invalid_argument("train --shipped: no shipped teacher for task '" + task + "' (" +
                                  SPRINGBOK_POLICY_DIR + "/" + task + "_teacher.bin)");
    }
    std::printf("springbok train --shipped: evaluating the shipped teacher %s\n", teacher.c_str());
    fs::create_directories(o.out);
    return EvaluateRun(teacher, o.out, std::max(o.eval_episodes, 1), o.threads, o.robot);
  }
  const std::string config_path = o.out + "/config.yaml";
  TrainConfig c;
  std::string checkpoint;
  int checkpoint_iteration = -1;
  if (o.resume) {
    if (!fs::exists(config_path)) {
      throw std::invalid_argument("train --resume: no run in '" + o.out + "' (" + config_path +
                                  " is missing)");
    }
    if (!o.config_file.empty()) {
      throw std::invalid_argument(
          "train --resume: the run's own config.yaml is used; drop --config (" + o.config_file +
          ")");
    }
    c = LoadTrainConfig(config_path, DefaultTrainConfig("flat"));
    // What the checkpoint fixes cannot change on resuming (--iterations and --threads can).
    if (!o.task.empty() && o.task != c.env.task) {
      throw std::invalid_argument("train --resume: the run in '" + o.out + "' trains task '" +
                                  c.env.task + "'; drop --task " + o.task);
    }
    if (o.envs > 0 && o.envs != c.env.num_envs) {
      throw std::invalid_argument("train --resume: the run in '" + o.out + "' has " +
                                  std::to_string(c.env.num_envs) + " environments; drop --envs " +
                                  std::to_string(o.envs));
    }
    if (o.seed >= 0 && static_cast<std::uint64_t>(o.seed) != c.runner.seed) {
      throw std::invalid_argument(
          "train --resume: the run in '" + o.out + "' has seed " + std::to_string(c.runner.seed) +
          " (its random state is in the checkpoint); drop --seed " + std::to_string(o.seed));
    }
    if (!o.init.empty()) {
      throw std::invalid_argument(
          "train --resume: the run continues from its checkpoint; drop --init " + o.init);
    }
    if (!o.robot.empty() && fs::absolute(o.robot).string() != c.env.robot) {
      throw std::invalid_argument("train --resume: the run in '" + o.out + "' trains robot '" +
                                  c.env.robot + "'; drop --robot " + o.robot);
    }
    checkpoint = LastCheckpoint(o.out, &checkpoint_iteration);
    if (checkpoint.empty()) {
      throw std::invalid_argument("train --resume: no model_<it>.ckpt in '" + o.out + "'");
    }
  } else {
    if (fs::exists(config_path)) {
      throw std::invalid_argument("train: '" + o.out +
                                  "' already holds a run (config.yaml); use --resume to continue "
                                  "it or another --out");
    }
    c = DefaultTrainConfig(task);
    if (!o.config_file.empty()) c = LoadTrainConfig(o.config_file, c);
  }
  if (o.iterations > 0) c.iterations = o.iterations;
  if (!o.robot.empty()) c.env.robot = fs::absolute(o.robot).string();  // resumable from anywhere
  if (o.envs > 0) c.env.num_envs = o.envs;
  if (o.threads >= 0) c.env.threads = o.threads;
  if (o.seed >= 0) c.runner.seed = static_cast<std::uint64_t>(o.seed);
  c.runner.log_dir = o.out;
  c.runner.print_progress = !o.quiet;
  env::ValidateEnvConfig(c.env, "command line");
  ValidateTraining(c, "command line");

  const std::string resolved = ToYaml(c);
  c.runner.policy_metadata = resolved;
  std::printf(
      "springbok train: task %s, robot %s, %d environments x %d steps per iteration, %d "
      "iterations%s\n",
      c.env.task.c_str(), c.env.robot.c_str(), c.env.num_envs, c.runner.num_steps_per_env,
      c.iterations, o.resume ? " (resuming)" : "");
  std::printf("--- resolved configuration (saved as %s) ---\n%s---\n", config_path.c_str(),
              resolved.c_str());
  std::fflush(stdout);

  // Everything that can fail on the inputs (the environment, the initial policy, the checkpoint)
  // comes before the run directory is written: a failed start leaves a new --out empty (so the
  // corrected command can use it) and a resumed run's files as they were.
  env::LocomotionEnv environment(c.env);
  ppo::ActorCriticConfig policy = c.policy;
  policy.obs_dim = environment.spec().obs_dim;
  policy.privileged_dim = environment.spec().privileged_dim;
  policy.action_dim = environment.spec().action_dim;
  ppo::Runner runner(&environment, policy, c.ppo, c.runner);
  if (!o.init.empty() && checkpoint.empty()) {
    ppo::LoadedPolicy initial = ppo::LoadPolicy(o.init);
    std::printf("initial policy: %s\n", o.init.c_str());
    const int P0 = initial.policy.config.privileged_dim, P = policy.privileged_dim;
    if (P0 < P) {  // e.g. a flat teacher (46) fine-tuned with the height scan (181)
      initial.policy = ppo::WidenPrivileged(initial.policy, P);
      initial.optimizer.reset();  // its moments are for the narrower network
      std::printf(
          "  privileged observation widened from %d to %d: the new features start with "
          "zero weights\n",
          P0, P);
    }
    const int Z0 = initial.policy.config.latent_dim, Z = policy.latent_dim;
    if (Z0 < Z) {  // policy.latent_dim raised: more channels from the privileged observation
      initial.policy = ppo::WidenLatent(initial.policy, Z);
      initial.optimizer.reset();
      std::printf(
          "  latent widened from %d to %d: the new channels start with zero weights in the "
          "actor\n",
          Z0, Z);
    }
    runner.InitializePolicy(initial.policy, initial.optimizer ? &*initial.optimizer : nullptr);
    if (initial.optimizer) {
      std::printf("  with the checkpoint's Adam state (step %lld); learning rate %.3g\n",
                  static_cast<long long>(initial.optimizer->adam.step), runner.learning_rate());
    } else {
      std::printf("  Adam from zero moments; learning rate %.3g\n", runner.learning_rate());
    }
  }
  if (!checkpoint.empty()) {
    runner.LoadCheckpoint(checkpoint);
    std::printf("resumed from %s (iteration %d)\n", checkpoint.c_str(), runner.iteration());
  }
  const int remaining = c.iterations - runner.iteration();
  if (remaining <= 0) {
    std::printf("nothing to do: the run has %d of %d iterations\n", runner.iteration(),
                c.iterations);
    return 0;
  }
  fs::create_directories(o.out);
  if (!o.resume || ReadFile(config_path) != resolved) {
    std::ofstream file = terrains::OpenAtomic(config_path);
    file << resolved;
    terrains::CommitAtomic(&file, config_path);
  }
  g_stop.store(false);
  const auto start = std::chrono::steady_clock::now();
  {
    struct InterruptScope {  // Ctrl-C stops after the iteration, until Learn returns or throws
      InterruptScope() { std::signal(SIGINT, OnInterrupt); }
      ~InterruptScope() { std::signal(SIGINT, SIG_DFL); }
    } interrupt;
    try {
      runner.Learn(remaining, &g_stop);
    } catch (...) {
      // A new run that fails before its first checkpoint (e.g. a diverged update) leaves --out
      // as a failed start does: empty, so that the corrected command can use it.
      int it = -1;
      if (!o.resume && LastCheckpoint(o.out, &it).empty()) {
        std::error_code ec;
        fs::remove(config_path, ec);
        fs::remove(o.out + "/progress.csv", ec);
      }
      throw;
    }
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  double collect = 0.0, update = 0.0;
  for (const auto& log : runner.history()) {
    collect += log.collect_seconds;
    update += log.update_seconds;
  }
  const double samples =
      static_cast<double>(runner.history().size()) * c.env.num_envs * c.runner.num_steps_per_env;
  std::printf(
      "%s after %d iterations: %.0f s wall, %.3g samples, collection %.0f samples/s (%.0f s), "
      "learning %.0f samples/s (%.0f s); policy in %s/policy.bin\n",
      g_stop.load() ? "stopped (Ctrl-C)" : "done", runner.iteration(), wall, samples,
      samples / std::max(collect, 1e-9), collect, samples / std::max(update, 1e-9), update,
      o.out.c_str());
  if (g_stop.load()) return 130;
  if (o.eval_episodes > 0) {
    std::printf("closing evaluation of %s/policy.bin:\n", o.out.c_str());
    return EvaluateRun(o.out + "/policy.bin", o.out, o.eval_episodes, c.env.threads);
  }
  return 0;
}

}  // namespace springbok::tools
