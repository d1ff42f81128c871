#include "learning/ppo/runner.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include "learning/ppo/policy_file.h"
#include "tests/learning/double_integrator.h"

namespace springbok::ppo {
namespace {

namespace fs = std::filesystem;
using testing::DoubleIntegratorEnv;
using testing::DoubleIntegratorParams;

ActorCriticConfig SmallConfig() { return testing::SmallDoubleIntegratorPolicy(); }

RunnerConfig QuietConfig(int steps) {
  RunnerConfig r;
  r.num_steps_per_env = steps;
  r.seed = 5;
  r.print_progress = false;
  return r;
}

std::string TempDir(const std::string& name) {
  return testing::FreshTempDir("springbok_runner_test", name);
}

void ExpectSameState(const Runner& a, const Runner& b) {
  EXPECT_EQ(a.iteration(), b.iteration());
  EXPECT_EQ(a.learning_rate(), b.learning_rate());
  EXPECT_EQ(a.policy().theta, b.policy().theta) << "weights differ";
  EXPECT_EQ(a.adam().m, b.adam().m);
  EXPECT_EQ(a.adam().v, b.adam().v);
  EXPECT_EQ(a.adam().step, b.adam().step);
  EXPECT_EQ(a.policy().obs_normalizer.mean, b.policy().obs_normalizer.mean);
  EXPECT_EQ(a.policy().obs_normalizer.var, b.policy().obs_normalizer.var);
}

// Check 5: 5 + 5 iterations with a checkpoint (and fresh runner and environment objects) in the
// middle equal 10 uninterrupted iterations, bit for bit. 25 steps per iteration: episodes of 100
// steps end in iterations 4 and 8, so the episode statistics are exercised too.
TEST(RunnerTest, ResumeContinuesBitForBit) {
  const DoubleIntegratorParams p;
  const std::string dir = TempDir("resume");
  DoubleIntegratorEnv env_a(16, p);
  Runner a(&env_a, SmallConfig(), PpoConfig{}, QuietConfig(25));
  a.Learn(10);

  const std::string path = dir + "/mid.ckpt";
  {
    DoubleIntegratorEnv env_b(16, p);
    Runner b(&env_b, SmallConfig(), PpoConfig{}, QuietConfig(25));
    b.Learn(5);
    b.SaveCheckpoint(path);
  }
  DoubleIntegratorEnv env_c(16, p);
  RunnerConfig other_seed = QuietConfig(25);
  other_seed.seed = 99;  // everything must come from the checkpoint
  Runner c(&env_c, SmallConfig(), PpoConfig{}, other_seed);
  c.LoadCheckpoint(path);
  EXPECT_EQ(c.iteration(), 5);
  c.Learn(5);
  ExpectSameState(a, c);
  ASSERT_EQ(c.history().size(), 5u);
  for (int k = 0; k < 5; ++k) {
    const IterationLog &x = a.history()[5 + k], &y = c.history()[k];
    EXPECT_EQ(x.mean_reward, y.mean_reward) << "iteration " << x.iteration;
    EXPECT_EQ(x.mean_episode_length, y.mean_episode_length) << "iteration " << x.iteration;
    EXPECT_EQ(x.update.kl, y.update.kl) << "iteration " << x.iteration;
    EXPECT_EQ(x.update.value, y.update.value) << "iteration " << x.iteration;
  }
  std::printf(
      "resume: theta[0..2] uninterrupted %.9g %.9g %.9g, resumed %.9g %.9g %.9g, lr %g %g\n",
      a.policy().theta[0], a.policy().theta[1], a.policy().theta[2], c.policy().theta[0],
      c.policy().theta[1], c.policy().theta[2], a.learning_rate(), c.learning_rate());
}

// Check 6: same seed, same weights with 1 and 2 TBB threads (300 envs: several row blocks).
TEST(RunnerTest, SameWeightsForOneAndTwoThreads) {
  const DoubleIntegratorParams p;
  auto run = [&](int threads) {
    DoubleIntegratorEnv env(300, p);
    nn::Vector theta;
    tbb::task_arena arena(threads);
    arena.execute([&] {
      Runner r(&env, SmallConfig(), PpoConfig{}, QuietConfig(8));
      r.Learn(3);
      theta = r.policy().theta;
    });
    return theta;
  };
  const nn::Vector t1 = run(1), t2 = run(2);
  EXPECT_EQ(t1, t2);
  std::printf("threads: |theta_1 - theta_2|_max = %g over %ld weights\n",
              (t1 - t2).cwiseAbs().maxCoeff(), static_cast<long>(t1.size()));
}

// The stop flag (set by `springbok train`'s Ctrl-C handler) ends Learn() after the iteration in
// which it was raised, with a checkpoint of that iteration.
class StopAfterSteps final : public VecEnv {
 public:
  StopAfterSteps(VecEnv* inner, int steps, std::atomic<bool>* stop)
      : inner_(inner), steps_(steps), stop_(stop) {}
  const VecEnvSpec& spec() const override { return inner_->spec(); }
  void Reset(std::uint64_t seed, VecEnvOutput* out) override { inner_->Reset(seed, out); }
  void Step(const nn::Matrix& a, VecEnvOutput* out) override {
    inner_->Step(a, out);
    if (--steps_ == 0) stop_->store(true);
  }
  void SaveState(std::string* b) const override { inner_->SaveState(b); }
  void LoadState(const std::string& b) override { inner_->LoadState(b); }

 private:
  VecEnv* inner_;
  int steps_;
  std::atomic<bool>* stop_;
};

TEST(RunnerTest, StopFlagEndsAfterTheCurrentIterationWithACheckpoint) {
  const std::string dir = TempDir("stop");
  DoubleIntegratorEnv inner(8, DoubleIntegratorParams{});
  std::atomic<bool> stop{false};
  StopAfterSteps env(&inner, 25 + 10, &stop);  // raised in iteration 2 of 25 steps each
  RunnerConfig rc = QuietConfig(25);
  rc.log_dir = dir;
  rc.save_interval = 100;
  Runner r(&env, SmallConfig(), PpoConfig{}, rc);
  EXPECT_EQ(r.Learn(10, &stop), 2);
  EXPECT_EQ(r.iteration(), 2);
  EXPECT_TRUE(fs::exists(dir + "/model_2.ckpt"));
  EXPECT_TRUE(fs::exists(dir + "/policy.bin"));
  EXPECT_EQ(r.Learn(10, &stop), 0) << "a raised flag stops before any iteration";
}

TEST(RunnerTest, InitializePolicyCopiesWeightsAndChecksTheArchitecture) {
  DoubleIntegratorEnv env_a(8, DoubleIntegratorParams{});
  Runner a(&env_a, SmallConfig(), PpoConfig{}, QuietConfig(10));
  a.Learn(2);
  DoubleIntegratorEnv env_b(8, DoubleIntegratorParams{});
  RunnerConfig other = QuietConfig(10);
  other.seed = 77;
  Runner b(&env_b, SmallConfig(), PpoConfig{}, other);
  ASSERT_NE(a.policy().theta, b.policy().theta);
  b.InitializePolicy(a.policy());
  EXPECT_EQ(a.policy().theta, b.policy().theta);
  EXPECT_EQ(a.policy().obs_normalizer.mean, b.policy().obs_normalizer.mean);
  EXPECT_EQ(b.iteration(), 0);
  b.Learn(1);  // and trains on from there
  EXPECT_NE(a.policy().theta, b.policy().theta);
  ActorCriticConfig wider = SmallConfig();
  wider.actor_hidden = {32, 16};
  DoubleIntegratorEnv env_c(8, DoubleIntegratorParams{});
  Runner c(&env_c, wider, PpoConfig{}, QuietConfig(10));
  EXPECT_THROW(c.InitializePolicy(a.policy()), std::invalid_argument);
}

// Without an optimiser state Adam starts from zero moments, under the adaptive schedule at its
// smallest rate (its first steps move every weight by about the rate: at the initial 1e-3 they
// undid a trained rough teacher, KL 80-177 in the first iteration); a fixed schedule keeps its
// rate. With a checkpoint's state (LoadPolicy) the run goes on with its moments and rate.
TEST(RunnerTest, InitializePolicyStartsAdamAtTheSmallestRateOrFromTheCheckpointsState) {
  const std::string dir = TempDir("init_optimizer");
  DoubleIntegratorEnv env_a(8, DoubleIntegratorParams{});
  RunnerConfig rc = QuietConfig(10);
  rc.log_dir = dir;
  rc.save_interval = 3;
  Runner a(&env_a, SmallConfig(), PpoConfig{}, rc);
  a.Learn(3);
  ASSERT_GT(a.adam().step, 0);

  DoubleIntegratorEnv env_b(8, DoubleIntegratorParams{});
  Runner b(&env_b, SmallConfig(), PpoConfig{}, QuietConfig(10));
  b.Learn(1);  // moments and a rate of its own, to be replaced
  b.InitializePolicy(a.policy());
  EXPECT_EQ(b.learning_rate(), PpoConfig{}.min_lr);
  EXPECT_EQ(b.adam().step, 0);
  EXPECT_TRUE(b.adam().m.isZero(0.0f));
  EXPECT_TRUE(b.adam().v.isZero(0.0f));
  b.Learn(1);
  EXPECT_GT(b.learning_rate(), PpoConfig{}.min_lr)
      << "the schedule raises it while the KL is small";

  PpoConfig fixed;
  fixed.adaptive_lr = false;
  fixed.learning_rate = 3e-4f;
  DoubleIntegratorEnv env_c(8, DoubleIntegratorParams{});
  Runner c(&env_c, SmallConfig(), fixed, QuietConfig(10));
  c.InitializePolicy(a.policy());
  EXPECT_EQ(c.learning_rate(), 3e-4f);

  const LoadedPolicy loaded = LoadPolicy(dir + "/model_3.ckpt");
  ASSERT_TRUE(loaded.optimizer.has_value());
  DoubleIntegratorEnv env_d(8, DoubleIntegratorParams{});
  Runner d(&env_d, SmallConfig(), PpoConfig{}, QuietConfig(10));
  d.InitializePolicy(loaded.policy, &*loaded.optimizer);
  EXPECT_EQ(d.learning_rate(), a.learning_rate());
  EXPECT_EQ(d.adam().m, a.adam().m);
  EXPECT_EQ(d.adam().v, a.adam().v);
  EXPECT_EQ(d.adam().step, a.adam().step);
  EXPECT_EQ(d.policy().theta, a.policy().theta);
  Runner e(&env_d, SmallConfig(), fixed, QuietConfig(10));
  e.InitializePolicy(loaded.policy, &*loaded.optimizer);
  EXPECT_EQ(e.learning_rate(), 3e-4f) << "a fixed schedule keeps its configured rate";
  EXPECT_EQ(e.adam().step, a.adam().step);

  OptimizerState wrong = *loaded.optimizer;
  wrong.adam.Reset(5);
  EXPECT_THROW(d.InitializePolicy(loaded.policy, &wrong), std::invalid_argument);
}

// max_action_std holds from the first rollout on: a new policy (init_noise_std 1) and one it
// starts from (sigma 1) are capped before sampling. Sampled above the cap and capped by the
// update's first step, the update's KL was about 2.5 (sigma 1 -> 0.35, one action), and the
// adaptive schedule dropped to min_lr.
TEST(RunnerTest, TheActionStdCapHoldsForTheFirstRollout) {
  PpoConfig capped;
  capped.max_action_std = 0.35f;
  DoubleIntegratorEnv env_a(8, DoubleIntegratorParams{});
  Runner a(&env_a, SmallConfig(), capped, QuietConfig(10));
  EXPECT_FLOAT_EQ(a.policy().log_std().array().exp().maxCoeff(), 0.35f);

  DoubleIntegratorEnv env_b(8, DoubleIntegratorParams{});
  Runner b(&env_b, SmallConfig(), PpoConfig{}, QuietConfig(10));
  ASSERT_FLOAT_EQ(b.policy().log_std().array().exp().minCoeff(), 1.0f);
  a.InitializePolicy(b.policy());
  EXPECT_FLOAT_EQ(a.policy().log_std().array().exp().maxCoeff(), 0.35f);
  a.Learn(1);
  EXPECT_LT(a.history().back().update.kl, 0.1);
}

TEST(RunnerTest, WritesCsvCheckpointsAndProgress) {
  const std::string dir = TempDir("log");
  DoubleIntegratorEnv env(8, DoubleIntegratorParams{});
  RunnerConfig rc = QuietConfig(25);
  rc.log_dir = dir;
  rc.save_interval = 2;
  rc.print_progress = true;
  Runner r(&env, SmallConfig(), PpoConfig{}, rc);
  ::testing::internal::CaptureStdout();
  r.Learn(5);
  const std::string out = ::testing::internal::GetCapturedStdout();
  for (const char* part : {"it ", "samples/s", "reward", "ep len", "kl", "lr", "ETA"}) {
    EXPECT_NE(out.find(part), std::string::npos) << part << " missing in\n" << out;
  }
  std::ifstream csv(dir + "/progress.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("iteration,total_steps,samples_per_second", 0), 0u) << header;
  EXPECT_NE(header.find("mean_reward,mean_episode_length"), std::string::npos);
  EXPECT_NE(header.find(",kl,learning_rate"), std::string::npos);
  EXPECT_NE(header.find("final_abs_position"), std::string::npos);
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 5);
  for (int it : {2, 4, 5}) {
    EXPECT_TRUE(fs::exists(dir + "/model_" + std::to_string(it) + ".ckpt")) << it;
  }
  // Episodes of 100 steps end at iteration 4 (100 / 25): a mean length of 100 is reported.
  EXPECT_EQ(r.history().back().mean_episode_length, 100.0);
}

TEST(RunnerTest, MismatchesAreNamed) {
  DoubleIntegratorEnv env(4, DoubleIntegratorParams{});
  ActorCriticConfig wrong = SmallConfig();
  wrong.obs_dim = 3;
  try {
    Runner r(&env, wrong, PpoConfig{}, QuietConfig(4));
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actor_critic.obs_dim = 3"), std::string::npos)
        << e.what();
  }
  const std::string dir = TempDir("mismatch");
  Runner a(&env, SmallConfig(), PpoConfig{}, QuietConfig(4));
  a.SaveCheckpoint(dir + "/a.ckpt");
  ActorCriticConfig wider = SmallConfig();
  wider.actor_hidden = {32, 16};
  Runner b(&env, wider, PpoConfig{}, QuietConfig(4));
  const nn::Vector before = b.policy().theta;
  try {
    b.LoadCheckpoint(dir + "/a.ckpt");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("actor_critic.actor_hidden is [16, 16] in the file"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(b.policy().theta, before);  // unchanged
}

}  // namespace
}  // namespace springbok::ppo
