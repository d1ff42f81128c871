// Evaluating designs with a policy (design/objective.h): every episode is run once to its end,
// results do not depend on the thread count or on which other designs are evaluated in the same
// call, the forward-velocity metrics agree with the trajectory, and bad designs are rejected
// before anything runs.
#include "design/objective.h"

#include <gtest/gtest.h>

#include <cmath>

#include "learning/env/config.h"
#include "learning/env/observation.h"

namespace springbok::design {
namespace {

ppo::ActorCritic SmallPolicy() {
  ppo::ActorCriticConfig c;
  c.obs_dim = env::kObsDim;
  c.privileged_dim = env::kPrivilegedDim;
  c.action_dim = env::kActionDim;
  c.encoder_hidden = {16};
  c.actor_hidden = {16};
  c.critic_hidden = {16};
  ppo::ActorCritic ac = ppo::MakeActorCritic(c, 11);
  return ac;
}

env::EnvConfig ShortTask() {
  env::EnvConfig t = env::TaskConfig("flat");
  t.termination.episode_length_s = 1.0;
  return t;
}

TEST(ObjectiveTest, EveryEpisodeEndsOnceAndMetricsAreConsistent) {
  EvaluationConfig config;
  config.episodes = 12;
  const auto r = EvaluateDesigns(SmallPolicy(), ShortTask(), {robots::CamDesign{}}, config);
  ASSERT_EQ(r.size(), 1u);
  ASSERT_EQ(r[0].episodes.size(), 12u);
  const auto& names = EvaluationMetricNames();
  auto at = [&](const std::vector<double>& e, const char* name) {
    return e[std::find(names.begin(), names.end(), name) - names.begin()];
  };
  double fell = 0.0;
  for (const auto& e : r[0].episodes) {
    EXPECT_EQ(at(e, "fell") + at(e, "time_out") + at(e, "diverged"), 1.0);
    EXPECT_LE(at(e, "length_s"), 1.0 + 1e-9);
    EXPECT_GT(at(e, "length_s"), 0.0);
    // |c_x - v_x| averaged is at least |c_x - mean v_x| (Jensen), command 1 m/s.
    EXPECT_GE(at(e, "forward_error") + 1e-12, std::abs(1.0 - at(e, "forward_velocity")));
    // Straight-line progress over the commanded distance (1 m/s x length): at most the path
    // length walked (one policy step of slack: progress is taken before the last step).
    EXPECT_LE(at(e, "progress") * at(e, "length_s"), at(e, "distance") + 0.05);
    EXPECT_EQ(at(e, "reached"), at(e, "fell") == 0.0 && at(e, "progress") >= 0.8 ? 1.0 : 0.0);
    fell += at(e, "fell");
  }
  EXPECT_NEAR(r[0].Mean("fell"), fell / 12.0, 1e-15);
  // Standard error of a 0/1 metric: sqrt(p (1 - p) n / (n - 1) / n).
  const double p = fell / 12.0;
  EXPECT_NEAR(r[0].StdError("fell"), std::sqrt(p * (1 - p) * 12.0 / 11.0 / 12.0), 1e-12);
}

TEST(ObjectiveTest, SameResultsForAnyThreadCountAndDesignList) {
  const robots::CamDesign spring{0.3, 0.05, 0.04, 0.2};
  EvaluationConfig config;
  config.episodes = 6;
  config.threads = 1;
  const auto one = EvaluateDesigns(SmallPolicy(), ShortTask(), {spring}, config);
  config.threads = 2;
  const auto two =
      EvaluateDesigns(SmallPolicy(), ShortTask(), {robots::CamDesign{}, spring}, config);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(one[0].episodes, two[1].episodes);
  EXPECT_NE(two[0].episodes, two[1].episodes) << "the design must change the rollouts";
}

TEST(ObjectiveTest, RejectsDesignsOutsideTheSpaceBeforeRunning) {
  EvaluationConfig config;
  config.episodes = 2;
  int called = 0;
  try {
    EvaluateDesigns(SmallPolicy(), ShortTask(),
                    {robots::CamDesign{}, robots::CamDesign{2.5, 0.05, 0.05, 0.0}}, config,
                    [&](int, const DesignEvaluation&) { ++called; });
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("qbar 2.5"), std::string::npos) << e.what();
  }
  EXPECT_EQ(called, 0);
  ppo::ActorCriticConfig wrong;
  wrong.obs_dim = 10;
  EXPECT_THROW(
      EvaluateDesigns(ppo::MakeActorCritic(wrong, 1), ShortTask(), {robots::CamDesign{}}, config),
      std::invalid_argument);
}

}  // namespace
}  // namespace springbok::design
