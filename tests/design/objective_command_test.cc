// External black-box objectives run through /bin/sh: values, JSON, and clear errors.
#include "design/objective_command.h"

#include <gtest/gtest.h>

#include <string>

namespace springbok::design {
namespace {

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(ObjectiveCommandTest, ParsesNumbersAndJsonLines) {
  EXPECT_EQ(ParseObjectiveOutput("2.5\n").value, 2.5);
  EXPECT_EQ(ParseObjectiveOutput("log line\n  -1e-3  \n\n").value, -1e-3);
  const ObjectiveReading r =
      ParseObjectiveOutput("{\"value\": 0.25, \"std\": 0.01, \"name\": \"a\"}");
  EXPECT_EQ(r.value, 0.25);
  EXPECT_EQ(r.std, 0.01);
  EXPECT_EQ(ParseObjectiveOutput("{\"value\":3}").std, 0.0);
  for (const char* bad : {"", "hello", "1.0 2.0", "nan", "inf", "{\"std\": 1}", "{\"value\": 1",
                          "{\"value\": 1, \"std\": -1}"}) {
    EXPECT_THROW(ParseObjectiveOutput(bad), std::invalid_argument) << bad;
  }
}

TEST(ObjectiveCommandTest, RunsTheProgramWithTheDesignOnItsCommandLine) {
  // awk computes x1^2 + 2 x2 from the appended arguments.
  const std::string cmd = "awk 'BEGIN { print ARGV[1] * ARGV[1] + 2 * ARGV[2] }'";
  EXPECT_DOUBLE_EQ(RunObjectiveCommand(cmd, Eigen::Vector2d(3.0, 0.5)).value, 10.0);
  const std::string json =
      "sh -c 'echo working >&2; echo \"{\\\"value\\\": $1, \\\"std\\\": 0.5}\"' sh";
  const ObjectiveReading r = RunObjectiveCommand(json, Eigen::Vector2d(-1.5, 7.0));
  EXPECT_EQ(r.value, -1.5);
  EXPECT_EQ(r.std, 0.5);
}

TEST(ObjectiveCommandTest, FailuresNameTheCommandTheDesignAndTheOutput) {
  const Eigen::Vector2d x(0.125, 4.0);
  struct Case {
    std::string cmd, printed;
  };
  for (const Case& c :
       {Case{"sh -c 'echo simulator crashed; exit 3' sh", "status 3"},
        Case{"sh -c 'echo garbage-output' sh", "garbage-output"},
        Case{"sh -c 'echo nan' sh", "not finite"}, Case{"sh -c 'true' sh", "printed nothing"}}) {
    try {
      RunObjectiveCommand(c.cmd, x);
      FAIL() << "expected an exception for " << c.cmd;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_TRUE(Contains(what, c.cmd)) << what;
      EXPECT_TRUE(Contains(what, "0.125 4")) << what;
      EXPECT_TRUE(Contains(what, c.printed)) << what;
    }
  }
}

}  // namespace
}  // namespace springbok::design
