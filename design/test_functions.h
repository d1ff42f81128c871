// Standard test problems for the optimiser (minimisation), with their known optima.
//
// Definitions follow Surjanovic and Bingham's Virtual Library of Simulation Experiments (Simon
// Fraser University), "Optimization Test Problems": Branin-Hoo, Hartmann 3-D and 6-D, Ackley
// (a = 20, b = 0.2, c = 2 pi), Rosenbrock. The constrained problem is ours: Branin restricted to
// the disk c(x) = 16 - (x1 - 2.5)^2 - (x2 - 7.5)^2 >= 0, which excludes all three global minima, so
// that the constrained optimum lies on the boundary.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

namespace springbok::design {

/// A box-bounded minimisation problem min f(x) s.t. c(x) >= 0, lower <= x <= upper.
struct TestFunction {
  std::string name;
  Eigen::VectorXd lower;  ///< box lower bounds (d).
  Eigen::VectorXd upper;  ///< box upper bounds (d).
  std::function<double(const Eigen::VectorXd&)> f;
  std::function<double(const Eigen::VectorXd&)> constraint;  ///< c(x) >= 0 is feasible; or empty.
  double f_star = 0.0;     ///< the (constrained) global minimum value.
  Eigen::VectorXd x_star;  ///< one global minimiser (d).

  int dim() const { return static_cast<int>(lower.size()); }
};

/// Branin-Hoo on [-5, 10] x [0, 15]; f* = 0.397887 at (-pi, 12.275), (pi, 2.275), (9.42478, 2.475).
TestFunction Branin();
/// Hartmann-3 on [0, 1]^3; f* = -3.86278 at (0.114614, 0.555649, 0.852547).
TestFunction Hartmann3();
/// Hartmann-6 on [0, 1]^6; f* = -3.32237. It has a local minimum of -3.2032 (kHartmann6LocalMin).
TestFunction Hartmann6();
/// The value of Hartmann-6's best local, non-global minimum.
inline constexpr double kHartmann6LocalMin = -3.2032;
/// Ackley in dim dimensions on [-32.768, 32.768]^dim; f* = 0 at the origin.
TestFunction Ackley(int dim);
/// Rosenbrock in dim >= 2 dimensions on [-2.048, 2.048]^dim; f* = 0 at (1, ..., 1).
TestFunction Rosenbrock(int dim);
/// Branin in the disk of radius 4 around (2.5, 7.5); f* = 1.7727822946 at (2.928692, 3.523038).
TestFunction BraninDisk();

/// Names accepted by MakeTestFunction.
std::vector<std::string> TestFunctionNames();

/// The test function called name (branin, hartmann3, hartmann6, ackley, rosenbrock, branin_disk);
/// dim is used by ackley and rosenbrock only. Throws std::invalid_argument naming the value.
TestFunction MakeTestFunction(const std::string& name, int dim = 2);

}  // namespace springbok::design
