// An external black-box objective: a program run once per evaluation (how users optimise their own
// simulators with `springbok optimize --objective-cmd`).
//
// The design x = (x_1, ..., x_d) is appended to the command line as d numbers (%.17g), and the
// whole line is run by /bin/sh, so `python3 sim.py --fast` works. The program's standard output
// must end with a line that is either one number ("0.25") or a flat JSON object with a number
// "value" and optionally "std", its standard error ({"value": 0.25, "std": 0.01}); earlier lines
// (logs) are ignored, standard error passes through to the console. A non-zero exit status, a last
// line that is neither form, or a non-finite value is an error naming the command, the design and
// the output.
#pragma once

#include <Eigen/Core>
#include <string>

namespace springbok::design {

/// One reading of an external objective.
struct ObjectiveReading {
  double value = 0.0;  ///< objective value (finite).
  double std = 0.0;    ///< its standard error (finite, >= 0; 0 when the program gave none).
};

/// Parses a program's standard output as described above. Throws std::invalid_argument with a
/// message that quotes the offending line.
ObjectiveReading ParseObjectiveOutput(const std::string& output);

/// The shell command line that evaluates x: command followed by the entries of x.
std::string ObjectiveCommandLine(const std::string& command, const Eigen::VectorXd& x);

/// Runs command on x and parses its output. Throws std::runtime_error naming the command line,
/// the exit status and what the program printed when it fails or prints no usable number.
ObjectiveReading RunObjectiveCommand(const std::string& command, const Eigen::VectorXd& x);

}  // namespace springbok::design
