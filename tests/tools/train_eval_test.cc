// `springbok train` and `springbok eval` (tools/train_command.h, tools/eval_command.h): the
// training configuration (keys, precedence, errors), a short run end to end with resume, and
// evaluation of the shipped flat teacher as a regression guard on the learning stack.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>

#include "design/objective.h"
#include "learning/env/config.h"
#include "learning/ppo/policy_file.h"
#include "tools/eval_command.h"
#include "tools/terrain_spec.h"
#include "tools/train_command.h"

namespace springbok::tools {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "springbok_train_eval_test" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The rows of a CSV file (no quoting), the header first, each split at its commas.
std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(Slurp(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string>& cells = rows.emplace_back();
    std::stringstream r(line);
    for (std::string cell; std::getline(r, cell, ',');) cells.push_back(cell);
  }
  return rows;
}

// Index of column `name` in a CSV header (header.size() if it has none).
long ColumnOf(const std::vector<std::string>& header, const std::string& name) {
  return std::find(header.begin(), header.end(), name) - header.begin();
}

void ExpectConfigError(const std::string& yaml, const std::vector<std::string>& fragments) {
  try {
    ParseTrainConfig(yaml, "my.yaml", DefaultTrainConfig("flat"));
    ADD_FAILURE() << "no error for: " << yaml;
  } catch (const env::ConfigError& e) {
    for (const auto& f : fragments) {
      EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  }
}

TEST(TrainConfigTest, NestedAndDottedKeysAndTaskPresets) {
  const TrainConfig c = ParseTrainConfig(
      "task: rough\n"
      "num_envs: 64\n"
      "rewards: {torque: -2.0e-5}\n"
      "ppo: {learning_rate: 5.0e-4, num_mini_batches: 2}\n"
      "policy.actor_hidden: [32, 16]\n"
      "policy: {activation: tanh}\n"
      "runner.num_steps_per_env: 12\n"
      "train: {iterations: 7}\n",
      "my.yaml", DefaultTrainConfig("flat"));
  EXPECT_EQ(c.env.task, "rough");
  EXPECT_EQ(c.env.curriculum.columns, env::TaskConfig("rough").curriculum.columns);
  EXPECT_EQ(c.env.num_envs, 64);
  EXPECT_EQ(c.env.rewards.torque, -2.0e-5);
  EXPECT_EQ(c.ppo.learning_rate, 5.0e-4f);
  EXPECT_EQ(c.ppo.num_mini_batches, 2);
  EXPECT_EQ(c.policy.actor_hidden, (std::vector<int>{32, 16}));
  EXPECT_EQ(c.policy.activation, nn::Activation::kTanh);
  EXPECT_EQ(c.runner.num_steps_per_env, 12);
  EXPECT_EQ(c.iterations, 7);
  // Everything else keeps the training defaults.
  EXPECT_EQ(c.ppo.gamma, DefaultTrainConfig("flat").ppo.gamma);
  // The printed form reads back to the same configuration.
  const TrainConfig back = ParseTrainConfig(ToYaml(c), "saved.yaml", DefaultTrainConfig("flat"));
  EXPECT_EQ(ToYaml(back), ToYaml(c));
}

TEST(TrainConfigTest, BadInputNamesFileKeyAndValue) {
  ExpectConfigError("ppo: {learning_rat: 1}\n", {"my.yaml", "ppo.learning_rat", "unknown key"});
  ExpectConfigError("ppo.num_learning_epochs: many\n",
                    {"my.yaml", "ppo.num_learning_epochs", "many", "integer"});
  ExpectConfigError("train.iterations: 0\n", {"my.yaml", "train.iterations", "0"});
  ExpectConfigError("policy.activation: relu6\n", {"my.yaml", "policy.activation", "relu6"});
  ExpectConfigError("policy.actor_hidden: [64, -1]\n", {"my.yaml", "actor_hidden"});
  ExpectConfigError("rewards.torqe: 1\n", {"my.yaml", "rewards.torqe"});
  ExpectConfigError("task: swimming\n", {"my.yaml", "task", "swimming"});
  ExpectConfigError("num_envs: [1, 2\n", {"my.yaml", "YAML"});
}

// A tiny configuration that trains in a second.
std::string TinyConfig(const std::string& dir) {
  const std::string path = dir + "/tiny.yaml";
  std::ofstream(path) << "num_envs: 6\n"
                         "threads: 1\n"
                         "runner: {num_steps_per_env: 5, save_interval: 2}\n"
                         "ppo.num_mini_batches: 2\n"
                         "ppo.num_learning_epochs: 2\n"
                         "policy: {encoder_hidden: [8], actor_hidden: [8], critic_hidden: [8]}\n"
                         "train.iterations: 3\n";
  return path;
}

// A quiet run of TinyConfig(dir) into `out`, without the closing evaluation.
TrainOptions TinyRun(const std::string& dir, const std::string& out) {
  TrainOptions o;
  o.config_file = TinyConfig(dir);
  o.quiet = true;
  o.eval_episodes = 0;
  o.out = out;
  return o;
}

// Resuming the run in `out`, quietly, without the closing evaluation.
TrainOptions ResumeOf(const std::string& out) {
  TrainOptions o;
  o.out = out;
  o.resume = true;
  o.quiet = true;
  o.eval_episodes = 0;
  return o;
}

TEST(TrainCommandTest, ShortRunWritesItsFilesAndResumesBitForBit) {
  const std::string dir = TempDir("run");
  TrainOptions o;
  o.config_file = TinyConfig(dir);
  o.quiet = true;
  o.eval_episodes = 0;
  // Uninterrupted: 3 iterations.
  o.out = dir + "/straight";
  ASSERT_EQ(RunTrain(o), 0);
  for (const char* f :
       {"config.yaml", "progress.csv", "model_2.ckpt", "model_3.ckpt", "policy.bin"}) {
    EXPECT_TRUE(fs::exists(o.out + "/" + f)) << f;
  }
  // Interrupted after 2, then resumed to 3.
  TrainOptions first = o;
  first.out = dir + "/resumed";
  first.iterations = 2;
  ASSERT_EQ(RunTrain(first), 0);
  // Starting again in a used directory without --resume is refused and changes nothing.
  const std::string before = Slurp(first.out + "/policy.bin");
  EXPECT_THROW(RunTrain(first), std::invalid_argument);
  EXPECT_EQ(Slurp(first.out + "/policy.bin"), before);
  TrainOptions resume;
  resume.out = first.out;
  resume.resume = true;
  resume.iterations = 3;
  resume.quiet = true;
  resume.eval_episodes = 2;
  ASSERT_EQ(RunTrain(resume), 0);
  const ppo::LoadedPolicy a = ppo::LoadPolicy(o.out + "/policy.bin");
  const ppo::LoadedPolicy b = ppo::LoadPolicy(first.out + "/policy.bin");
  EXPECT_EQ(a.policy.theta, b.policy.theta) << "resumed run differs from the uninterrupted one";
  // The closing evaluation (2 episodes per design) ran only after the resumed run.
  EXPECT_FALSE(fs::exists(o.out + "/eval_summary.csv"));
  EXPECT_TRUE(fs::exists(first.out + "/eval_summary.csv"));
  // The progress log has one row per iteration across the resume (plus the header).
  std::ifstream csv(first.out + "/progress.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 4);
  // A resume without a run, or with a config file, is refused.
  TrainOptions nothing = resume;
  nothing.out = dir + "/nothing";
  EXPECT_THROW(RunTrain(nothing), std::invalid_argument);
  TrainOptions with_config = resume;
  with_config.config_file = o.config_file;
  EXPECT_THROW(RunTrain(with_config), std::invalid_argument);
}

// Reads the data rows of a progress log: their iterations, and whether every line was complete.
std::vector<int> LoggedIterations(const std::string& path, bool* complete) {
  const std::string text = Slurp(path);
  *complete = !text.empty() && text.back() == '\n';
  std::vector<int> its;
  std::istringstream lines(text);
  std::string line;
  std::getline(lines, line);  // header
  while (std::getline(lines, line)) its.push_back(std::stoi(line));
  return its;
}

// A start that fails on its inputs writes nothing into --out (the corrected command can use it),
// a resume that fails or has nothing to do leaves the run's config.yaml as it was, and what the
// checkpoint fixes (task, environments, seed) cannot be changed on resuming.
TEST(TrainCommandTest, FailedStartsAndResumesLeaveTheRunAsItWas) {
  const std::string dir = TempDir("failed_starts");
  TrainOptions o = TinyRun(dir, dir + "/run");
  o.init = o.config_file;  // not a policy
  EXPECT_THROW(RunTrain(o), std::runtime_error);
  EXPECT_FALSE(fs::exists(o.out + "/config.yaml"));
  o.init.clear();
  o.iterations = 2;
  ASSERT_EQ(RunTrain(o), 0);  // the same directory, now that the command is right
  const std::string config = Slurp(o.out + "/config.yaml");

  TrainOptions resume = ResumeOf(o.out);
  resume.iterations = 3;
  TrainOptions bad = resume;
  bad.envs = 7;
  EXPECT_THROW(RunTrain(bad), std::invalid_argument);
  bad = resume;
  bad.task = "rough";
  EXPECT_THROW(RunTrain(bad), std::invalid_argument);
  bad = resume;
  bad.seed = 5;
  EXPECT_THROW(RunTrain(bad), std::invalid_argument);
  bad = resume;
  bad.iterations = 1;  // fewer than the run has: nothing to do
  EXPECT_EQ(RunTrain(bad), 0);
  EXPECT_EQ(Slurp(o.out + "/config.yaml"), config);
  bad = resume;
  bad.init = o.out + "/policy.bin";  // a resumed run continues from its checkpoint
  EXPECT_THROW(RunTrain(bad), std::invalid_argument);
  // A progress log with other columns is refused before anything is written.
  const std::string log = Slurp(o.out + "/progress.csv");
  std::ofstream(o.out + "/progress.csv") << "iteration,total_steps,something_else\n1,30,2\n";
  EXPECT_THROW(RunTrain(resume), std::runtime_error);
  EXPECT_EQ(Slurp(o.out + "/config.yaml"), config);
  std::ofstream(o.out + "/progress.csv") << log;
  bad = resume;
  bad.task = "flat";  // the run's own task may be named
  EXPECT_EQ(RunTrain(bad), 0);
}

// A new run whose update diverges before its first checkpoint (here a finite but absurd reward
// weight overflows the returns) stops with an error and leaves --out as a failed start does.
TEST(TrainCommandTest, DivergedUpdateStopsWithoutSavingIt) {
  const std::string dir = TempDir("diverged");
  const TrainOptions o = TinyRun(dir, dir + "/run");
  std::ofstream(o.config_file, std::ios::app) << "rewards.tracking_lin_vel: 1.0e36\n";
  try {
    RunTrain(o);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out + "/config.yaml"));
  EXPECT_FALSE(fs::exists(o.out + "/policy.bin"));
}

// --robot: a run trains the robot of a URDF file (here the reference ANYmal C), records it as
// an absolute path in its configuration and policy, resumes and evaluates with it; a missing
// file is an error naming it, and a resume cannot change the robot.
TEST(TrainCommandTest, RobotFromAUrdfTrainsResumesAndEvaluates) {
  const std::string dir = TempDir("robot");
  TrainOptions o = TinyRun(dir, dir + "/run");
  o.iterations = 2;
  o.robot = SPRINGBOK_TEST_URDF;
  ASSERT_EQ(RunTrain(o), 0);
  const std::string robot_line = "robot: " + fs::absolute(SPRINGBOK_TEST_URDF).string() + "\n";
  EXPECT_NE(Slurp(o.out + "/config.yaml").find(robot_line), std::string::npos);
  EXPECT_NE(ppo::LoadPolicy(o.out + "/policy.bin").metadata.find(robot_line), std::string::npos);
  TrainOptions resume = ResumeOf(o.out);
  resume.iterations = 3;
  TrainOptions other = resume;
  other.robot = dir + "/tiny.yaml";  // another file
  EXPECT_THROW(RunTrain(other), std::invalid_argument);
  ASSERT_EQ(RunTrain(resume), 0);
  EvalOptions e;
  e.policy = o.out + "/policy.bin";
  e.designs = {"baseline"};
  e.episodes = 2;
  e.episode_length = 0.1;
  e.out = dir + "/eval";
  EXPECT_EQ(RunEval(e), 0);
  e.robot = dir + "/missing.urdf";
  try {
    RunEval(e);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("missing.urdf"), std::string::npos) << err.what();
  }
}

// A run killed after its last checkpoint had logged iterations it runs again on resuming, and a
// kill mid-write leaves half a row: the resumed log has each iteration once, every row whole.
TEST(TrainCommandTest, ResumedProgressLogHasEachIterationOnce) {
  const std::string dir = TempDir("resumed_log");
  const TrainOptions o = TinyRun(dir, dir + "/run");  // checkpoints every 2 iterations
  ASSERT_EQ(RunTrain(o), 0);                          // 3 iterations: model_2 and the final model_3
  fs::remove(o.out + "/model_3.ckpt");
  std::ofstream(o.out + "/progress.csv", std::ios::app) << "4,120,9";  // cut short
  ASSERT_EQ(RunTrain(ResumeOf(o.out)), 0);  // from model_2: iteration 3 again
  bool complete = false;
  EXPECT_EQ(LoggedIterations(o.out + "/progress.csv", &complete), (std::vector<int>{1, 2, 3}));
  EXPECT_TRUE(complete);
}

TEST(TerrainSpecTest, TypeAndOptionalDifficulty) {
  EXPECT_EQ(ParseTerrainSpec("rough").difficulty, 1.0);
  EXPECT_EQ(ParseTerrainSpec("stairs_up:0.5").difficulty, 0.5);
  for (const char* bad : {"rough:", "rough:1.5", "rough:x", "lava:0.5"}) {
    EXPECT_THROW(ParseTerrainSpec(bad), std::invalid_argument) << bad;
  }
}

TEST(EvalCommandTest, RejectsBadDesignsPoliciesAndCommands) {
  const std::string dir = TempDir("eval_errors");
  TrainOptions t;
  t.config_file = TinyConfig(dir);
  t.quiet = true;
  t.out = dir + "/run";
  t.iterations = 1;
  t.eval_episodes = 0;
  ASSERT_EQ(RunTrain(t), 0);
  EvalOptions e;
  e.policy = t.out + "/policy.bin";
  e.episodes = 2;
  e.episode_length = 0.2;
  e.out = dir + "/eval";
  e.designs = {"0.5,0.2,0.2,0"};  // a = 20 cm: outside the box
  EXPECT_THROW(RunEval(e), std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir + "/eval_summary.csv"));
  e.designs = {"0.5,0.05"};
  EXPECT_THROW(RunEval(e), std::invalid_argument);
  e.designs = {"0.5,0.05,0.05,zero"};
  EXPECT_THROW(RunEval(e), std::invalid_argument);
  e.designs = {"baseline"};
  e.command = "1,0";
  EXPECT_THROW(RunEval(e), std::invalid_argument);
  e.command = "1,0,0";
  EXPECT_EQ(RunEval(e), 0);
  EXPECT_TRUE(fs::exists(dir + "/eval_summary.csv"));
  EXPECT_TRUE(fs::exists(dir + "/eval_summary.json"));
  EXPECT_TRUE(fs::exists(dir + "/eval_episodes.csv"));
  e.policy = dir + "/eval_summary.csv";  // not a checkpoint
  EXPECT_THROW(RunEval(e), std::runtime_error);
  // Lengths that never end or are not numbers, and thread counts past the limit.
  e.policy = t.out + "/policy.bin";
  for (const double length : {1e10, std::numeric_limits<double>::quiet_NaN(), -1.0}) {
    EvalOptions bad = e;
    bad.episode_length = length;
    EXPECT_THROW(RunEval(bad), std::invalid_argument) << length;
  }
  EvalOptions bad = e;
  bad.threads = 70000;
  EXPECT_THROW(RunEval(bad), std::invalid_argument);
  // An output that cannot be written fails before the rollouts and replaces none of the files.
  const std::string summary = Slurp(dir + "/eval_summary.csv");
  fs::create_directories(dir + "/eval_summary.json.d");
  fs::rename(dir + "/eval_summary.json", dir + "/eval_summary.json.kept");
  fs::rename(dir + "/eval_summary.json.d", dir + "/eval_summary.json");  // now a directory
  bad = e;
  bad.designs = {"first-principles"};
  EXPECT_THROW(RunEval(bad), std::runtime_error);
  EXPECT_EQ(Slurp(dir + "/eval_summary.csv"), summary);
  bad.out = dir + "/no_such_dir/eval";
  EXPECT_THROW(RunEval(bad), std::runtime_error);
  bad = e;
  bad.command = "1e308,0,0";  // gave inf metrics with exit code 0
  EXPECT_THROW(RunEval(bad), std::invalid_argument);
  // A policy whose input sizes fit no task is refused before the rollouts, naming its file.
  ppo::ActorCriticConfig odd = ppo::LoadPolicy(e.policy).policy.config;
  odd.privileged_dim = 50;
  ppo::SavePolicy(ppo::MakeActorCritic(odd, 1), dir + "/odd.bin");
  bad = e;
  bad.policy = dir + "/odd.bin";
  try {
    RunEval(bad);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find(dir + "/odd.bin: the policy's sizes"), std::string::npos)
        << err.what();
  }
  // A designs file without a design is an error, not a silent baseline.
  std::ofstream(dir + "/designs.txt") << "# qbar,a,b,phi0\n\n";
  bad = e;
  bad.designs = {};
  bad.designs_file = dir + "/designs.txt";
  EXPECT_THROW(RunEval(bad), std::invalid_argument);
  // A run's own saved configuration (training keys included) is a valid --config.
  EvalOptions with_config = e;
  with_config.config_file = t.out + "/config.yaml";
  with_config.out = dir + "/eval_config";
  EXPECT_EQ(RunEval(with_config), 0);
}

// --terrain-row and --terrain put every episode on one curriculum row of one terrain type (the
// per-episode terrain_row column shows it); a row outside the curriculum or an unknown type is a
// clear error.
// --init with a run's checkpoint is a fine-tune: the new run (here with another entropy
// coefficient) goes on with the checkpoint's Adam moments and learning rate, from iteration 0.
TEST(TrainCommandTest, InitFromACheckpointTakesItsOptimizer) {
  const std::string dir = TempDir("init_checkpoint");
  const TrainOptions first = TinyRun(dir, dir + "/first");
  ASSERT_EQ(RunTrain(first), 0);
  const ppo::LoadedPolicy saved = ppo::LoadPolicy(first.out + "/model_3.ckpt");
  ASSERT_TRUE(saved.optimizer.has_value());
  TrainOptions fine = TinyRun(dir, dir + "/fine");
  {
    std::ofstream out(dir + "/fine.yaml");
    out << std::ifstream(fine.config_file).rdbuf() << "ppo.entropy_coef: 0.002\n";
  }
  fine.config_file = dir + "/fine.yaml";
  fine.init = first.out + "/model_3.ckpt";
  fine.iterations = 1;
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunTrain(fine), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  char expected[128];
  std::snprintf(expected, sizeof expected,
                "with the checkpoint's Adam state (step %lld); learning rate %.3g",
                static_cast<long long>(saved.optimizer->adam.step), saved.optimizer->learning_rate);
  EXPECT_NE(printed.find(expected), std::string::npos) << printed;
  const ppo::LoadedPolicy after = ppo::LoadPolicy(fine.out + "/model_1.ckpt");
  EXPECT_EQ(after.iteration, 1);
  ASSERT_TRUE(after.optimizer.has_value());
  EXPECT_GT(after.optimizer->adam.step, saved.optimizer->adam.step);
}

// A flat policy (46 privileged features) starts a rough run, whose preset adds the height scan:
// the run widens it to 181 (the equivalence of the widened policy is actor_critic_test's), and
// eval keeps the scan for that policy on a task without it.
TEST(TrainCommandTest, FlatPolicyInitialisesAHeightScanRun) {
  const std::string dir = TempDir("widen");
  TrainOptions flat;
  flat.config_file = TinyConfig(dir);
  flat.quiet = true;
  flat.eval_episodes = 0;
  flat.iterations = 1;
  flat.out = dir + "/flat";
  ASSERT_EQ(RunTrain(flat), 0);
  ASSERT_EQ(ppo::LoadPolicy(flat.out + "/policy.bin").policy.config.privileged_dim, 46);
  TrainOptions rough = flat;
  rough.task = "rough";
  rough.init = flat.out + "/policy.bin";
  rough.out = dir + "/rough";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunTrain(rough), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("privileged observation widened from 46 to 181"), std::string::npos)
      << printed;
  EXPECT_NE(printed.find("Adam from zero moments; learning rate 1e-05"), std::string::npos)
      << printed;
  EXPECT_EQ(ppo::LoadPolicy(rough.out + "/policy.bin").policy.config.privileged_dim, 181);
  // Evaluated on the flat task (whose preset has no scan), the policy's input decides: it runs.
  EvalOptions e;
  e.policy = rough.out + "/policy.bin";
  e.task = "flat";
  e.designs = {"baseline"};
  e.episodes = 2;
  e.episode_length = 0.1;
  e.out = dir + "/eval_flat";
  EXPECT_EQ(RunEval(e), 0);
  // A rough policy saved before the scan existed (46 inputs, no observation key in its training
  // configuration, whose rough preset now has the scan) still evaluates on its own task.
  ppo::LoadedPolicy old = ppo::LoadPolicy(flat.out + "/policy.bin");
  std::string metadata;
  std::istringstream lines(old.metadata);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("observation.", 0) == 0) continue;
    metadata += (line.rfind("task:", 0) == 0 ? std::string("task: rough") : line) + "\n";
  }
  ASSERT_NE(metadata.find("task: rough"), std::string::npos);
  ppo::SavePolicy(old.policy, dir + "/old_rough.bin", metadata);
  e.policy = dir + "/old_rough.bin";
  e.task = "";
  e.out = dir + "/eval_old";
  EXPECT_EQ(RunEval(e), 0);
}

// A run with a wider policy.latent_dim starts from a narrower checkpoint by widening it (the
// equivalence is actor_critic_test's); its Adam moments, for the narrower network, are dropped.
TEST(TrainCommandTest, InitWidensTheLatent) {
  const std::string dir = TempDir("widen_latent");
  TrainOptions narrow = TinyRun(dir, dir + "/narrow");
  narrow.iterations = 2;
  ASSERT_EQ(RunTrain(narrow), 0);
  ASSERT_EQ(ppo::LoadPolicy(narrow.out + "/policy.bin").policy.config.latent_dim, 16);
  const std::string wide_yaml = dir + "/wide.yaml";
  std::ofstream(wide_yaml) << Slurp(TinyConfig(dir)) << "policy.latent_dim: 24\n";
  TrainOptions wide = TinyRun(dir, dir + "/wide");
  wide.config_file = wide_yaml;
  wide.iterations = 1;
  wide.init = narrow.out + "/model_2.ckpt";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunTrain(wide), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("latent widened from 16 to 24"), std::string::npos) << printed;
  EXPECT_NE(printed.find("Adam from zero moments"), std::string::npos) << printed;
  const ppo::LoadedPolicy loaded = ppo::LoadPolicy(wide.out + "/policy.bin");
  EXPECT_EQ(loaded.policy.config.latent_dim, 24);
  EXPECT_EQ(loaded.policy.actor.widths.front(), loaded.policy.config.obs_dim + 24);
  // Narrowing is not a widening: the run's configuration must match the policy.
  const std::string narrower_yaml = dir + "/narrower.yaml";
  std::ofstream(narrower_yaml) << Slurp(TinyConfig(dir)) << "policy.latent_dim: 8\n";
  TrainOptions narrower = TinyRun(dir, dir + "/narrower");
  narrower.config_file = narrower_yaml;
  narrower.init = narrow.out + "/policy.bin";
  try {
    RunTrain(narrower);
    ADD_FAILURE() << "no error for a latent of 8 from a policy of 16";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find("latent_dim"), std::string::npos) << err.what();
  }
  EXPECT_FALSE(fs::exists(narrower.out + "/config.yaml"));
}

// On one row, an episode whose commanded path reaches past the tile (8 m tiles: 4 m from the
// spawn point to the edge) is noted, with the episode length that keeps `reached` on the row.
TEST(EvalCommandTest, APathBeyondTheTileIsNoted) {
  EvalOptions e;
  e.policy = SPRINGBOK_FLAT_TEACHER;
  e.task = "rough";
  e.designs = {"baseline"};
  e.episodes = 1;
  e.terrain_row = 3;
  e.command = "0,0.5,0";
  const std::string dir = TempDir("eval_path");
  e.out = dir + "/eval";
  for (const double length : {10.0, 10.5}) {
    e.episode_length = length;
    ::testing::internal::CaptureStdout();
    ASSERT_EQ(RunEval(e), 0);
    const std::string printed = ::testing::internal::GetCapturedStdout();
    const bool noted =
        printed.find(
            "note: the commanded path, 5.25 m, is longer than the 4 m from the spawn "
            "point to the tile's edge") != std::string::npos &&
        printed.find("(--episode-length 10 keeps it on row 3)") != std::string::npos;
    EXPECT_EQ(noted, length > 10.0) << printed;
  }
  // Starts up to 1 m off the centre leave 3 m to the edge: 7.5 s at 0.5 m/s is the most.
  const std::string offset = dir + "/offset.yaml";
  std::ofstream(offset) << "randomization.spawn_offset: 1\n";
  e.config_file = offset;
  e.episode_length = 8.0;
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunEval(e), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("longer than the 3 m from the spawn point to the tile's edge"),
            std::string::npos)
      << printed;
  EXPECT_NE(printed.find("(--episode-length 7.5 keeps it on row 3)"), std::string::npos) << printed;
}

// A runner checkpoint holds no configuration: eval takes its run's config.yaml (so that a
// checkpoint and the run's policy.bin are evaluated on the same task), and says so; a checkpoint
// without its run directory gets the preset.
TEST(EvalCommandTest, ACheckpointIsEvaluatedOnItsRunsConfiguration) {
  const std::string dir = TempDir("eval_checkpoint");
  TrainOptions o = TinyRun(dir, dir + "/run");
  {
    std::ofstream out(dir + "/rows.yaml");
    out << std::ifstream(o.config_file).rdbuf() << "curriculum.num_rows: 3\n";
  }
  o.config_file = dir + "/rows.yaml";
  ASSERT_EQ(RunTrain(o), 0);
  EvalOptions e;
  e.designs = {"baseline"};
  e.episodes = 2;
  e.episode_length = 0.1;
  e.out = dir + "/eval";
  for (const std::string& policy : {o.out + "/model_3.ckpt", o.out + "/policy.bin"}) {
    e.policy = policy;
    ::testing::internal::CaptureStdout();
    ASSERT_EQ(RunEval(e), 0);
    const std::string printed = ::testing::internal::GetCapturedStdout();
    const std::string source = policy.ends_with(".ckpt") ? o.out + "/config.yaml" : policy;
    EXPECT_NE(printed.find("task configuration: the training configuration (" + source + ")"),
              std::string::npos)
        << printed;
    EXPECT_NE(printed.find("of 3, columns flat"), std::string::npos) << printed;
  }
  fs::copy_file(o.out + "/model_3.ckpt", dir + "/alone.ckpt");
  e.policy = dir + "/alone.ckpt";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunEval(e), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("task configuration: the flat preset (no training configuration)"),
            std::string::npos)
      << printed;
  EXPECT_NE(printed.find("rows 0 to 0 of 1, columns flat"), std::string::npos) << printed;
}

TEST(EvalCommandTest, TerrainRowAndTypeSelectTheTiles) {
  EvalOptions e;
  e.policy = SPRINGBOK_FLAT_TEACHER;
  e.task = "rough";
  e.designs = {"baseline"};
  e.episodes = 4;
  e.episode_length = 0.1;
  e.out = TempDir("eval_rows") + "/eval";
  e.terrain_row = 10;  // rows 0-9
  try {
    RunEval(e);
    ADD_FAILURE() << "no error for row 10";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find("--terrain-row: 10"), std::string::npos) << err.what();
  }
  e.terrain_row = 7;
  e.terrain = "lava";
  try {
    RunEval(e);
    ADD_FAILURE() << "no error for terrain lava";
  } catch (const std::invalid_argument& err) {
    EXPECT_NE(std::string(err.what()).find("--terrain: unknown terrain type 'lava'"),
              std::string::npos)
        << err.what();
  }
  EXPECT_FALSE(fs::exists(e.out + "_episodes.csv"));
  e.terrain = "stepping_stones";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunEval(e), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("terrain: rows 7 to 7 of 10, columns stepping_stones"), std::string::npos)
      << printed;
  EXPECT_EQ(printed.find("note: the commanded path"), std::string::npos) << printed;
  const std::vector<std::vector<std::string>> csv = ReadCsv(e.out + "_episodes.csv");
  ASSERT_EQ(csv.size(), 1u + 4u);
  const long row_col = ColumnOf(csv[0], "terrain_row");
  ASSERT_LT(row_col, static_cast<long>(csv[0].size()));
  for (std::size_t k = 1; k < csv.size(); ++k) {
    ASSERT_EQ(csv[k].size(), csv[0].size());
    EXPECT_EQ(std::stod(csv[k][row_col]), 7.0) << k;
  }
}

// Each episode is labelled with its tile's terrain, and the labels are the ground it walked on:
// the flat teacher (no height scan) walks on the flat column and falls into the gaps of the
// hardest stepping stones (0.3 m stones, 0.3 m gaps).
TEST(EvalCommandTest, EpisodesAreLabelledAndSummarisedByTerrainColumn) {
  const std::string dir = TempDir("eval_by_terrain");
  {
    std::ofstream yaml(dir + "/columns.yaml");
    yaml << "curriculum.columns: [stepping_stones, flat]\n";
  }
  EvalOptions e;
  e.policy = SPRINGBOK_FLAT_TEACHER;
  e.task = "rough";
  e.config_file = dir + "/columns.yaml";
  e.designs = {"baseline"};
  e.episodes = 8;
  e.episode_length = 4.0;
  e.terrain_row = 9;
  e.out = dir + "/eval";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunEval(e), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  const std::vector<std::vector<std::string>> csv = ReadCsv(e.out + "_episodes.csv");
  ASSERT_FALSE(csv.empty());
  const std::vector<std::string>& header = csv[0];
  const long terrain = ColumnOf(header, "terrain"), fell = ColumnOf(header, "fell"),
             reached = ColumnOf(header, "reached");
  ASSERT_LT(std::max({terrain, fell, reached}), static_cast<long>(header.size()));
  std::map<std::string, std::vector<double>> falls, reaches;
  for (std::size_t k = 1; k < csv.size(); ++k) {
    ASSERT_EQ(csv[k].size(), header.size()) << k;
    falls[csv[k][terrain]].push_back(std::stod(csv[k][fell]));
    reaches[csv[k][terrain]].push_back(std::stod(csv[k][reached]));
  }
  ASSERT_EQ(falls.size(), 2u);
  ASSERT_EQ(falls["flat"].size(), 4u);
  ASSERT_EQ(falls["stepping_stones"].size(), 4u);
  const auto mean = [](const std::vector<double>& v) {
    return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  };
  EXPECT_EQ(mean(falls["flat"]), 0.0);
  EXPECT_EQ(mean(reaches["flat"]), 1.0);
  EXPECT_GE(mean(falls["stepping_stones"]), 0.75);
  char expected[160];
  std::snprintf(expected, sizeof(expected), "  %-16s reached %.4f +- ", "flat",
                mean(reaches["flat"]));
  EXPECT_NE(printed.find("by terrain column, all designs:"), std::string::npos) << printed;
  EXPECT_NE(printed.find(expected), std::string::npos) << printed;
  std::snprintf(expected, sizeof(expected), "  %-16s reached %.4f +- ", "stepping_stones",
                mean(reaches["stepping_stones"]));
  EXPECT_NE(printed.find(expected), std::string::npos) << printed;
}

TEST(TrainCommandTest, ShippedEvaluatesTheShippedTeacher) {
  const std::string dir = TempDir("shipped");
  ASSERT_EQ(ShippedTeacher("flat"), SPRINGBOK_FLAT_TEACHER);
  EXPECT_EQ(ShippedTeacher("payload"), "");  // a task nothing is shipped for
  TrainOptions o;
  o.shipped = true;
  o.eval_episodes = 2;
  o.out = dir + "/run";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunTrain(o), 0);
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("flat_teacher.bin"), std::string::npos) << printed;
  EXPECT_TRUE(fs::exists(o.out + "/eval_summary.json"));
  EXPECT_FALSE(fs::exists(o.out + "/config.yaml")) << "nothing was trained";
  // With --robot the shipped teacher is evaluated on that robot.
  o.robot = SPRINGBOK_TEST_URDF;
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(RunTrain(o), 0);
  const std::string on_urdf = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(on_urdf.find("(robot " + fs::absolute(SPRINGBOK_TEST_URDF).string() + ")"),
            std::string::npos)
      << on_urdf;
  o.robot.clear();
  o.task = "payload";
  EXPECT_THROW(RunTrain(o), std::invalid_argument);
  o.task = "moon";  // an unknown task is named as such
  try {
    RunTrain(o);
    ADD_FAILURE() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("moon"), std::string::npos) << e.what();
  }
}

// The shipped flat teacher walks: 1 m/s forward on flat ground with the rigid baseline, a few
// episodes of 10 s (the regression guard: forward error below 0.2 m/s, no falls).
TEST(ShippedTeacherTest, WalksForwardOnFlatGround) {
  const ppo::LoadedPolicy teacher = ppo::LoadPolicy(SPRINGBOK_FLAT_TEACHER);
  env::EnvConfig task =
      ParseTrainConfig(teacher.metadata, "metadata", DefaultTrainConfig("flat")).env;
  task.termination.episode_length_s = 10.0;
  design::EvaluationConfig config;
  config.episodes = 8;
  config.command = {1.0, 0.0, 0.0};
  const auto r = design::EvaluateDesigns(teacher.policy, task, {robots::CamDesign{}}, config);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].Mean("fell"), 0.0);
  EXPECT_LT(r[0].Mean("forward_error"), 0.2);
  EXPECT_GT(r[0].Mean("forward_velocity"), 0.8);
}

}  // namespace
}  // namespace springbok::tools
