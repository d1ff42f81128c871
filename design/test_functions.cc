#include "design/test_functions.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace springbok::design {
namespace {

double BraninValue(const Eigen::VectorXd& x) {
  constexpr double kPi = std::numbers::pi;
  const double b = 5.1 / (4.0 * kPi * kPi), c = 5.0 / kPi, r = 6.0, s = 10.0;
  const double t = 1.0 / (8.0 * kPi);
  const double q = x[1] - b * x[0] * x[0] + c * x[0] - r;
  return q * q + s * (1.0 - t) * std::cos(x[0]) + s;
}

// Hartmann family: f(x) = -sum_i alpha_i exp(-sum_j A_ij (x_j - P_ij)^2).
template <int D>
double HartmannValue(const double (&a)[4][D], const double (&p)[4][D], const Eigen::VectorXd& x) {
  constexpr double kAlpha[4] = {1.0, 1.2, 3.0, 3.2};
  double f = 0.0;
  for (int i = 0; i < 4; ++i) {
    double e = 0.0;
    for (int j = 0; j < D; ++j) e += a[i][j] * (x[j] - 1e-4 * p[i][j]) * (x[j] - 1e-4 * p[i][j]);
    f -= kAlpha[i] * std::exp(-e);
  }
  return f;
}

constexpr double kA3[4][3] = {{3, 10, 30}, {0.1, 10, 35}, {3, 10, 30}, {0.1, 10, 35}};
constexpr double kP3[4][3] = {
    {3689, 1170, 2673}, {4699, 4387, 7470}, {1091, 8732, 5547}, {381, 5743, 8828}};
constexpr double kA6[4][6] = {{10, 3, 17, 3.5, 1.7, 8},
                              {0.05, 10, 17, 0.1, 8, 14},
                              {3, 3.5, 1.7, 10, 17, 8},
                              {17, 8, 0.05, 10, 0.1, 14}};
constexpr double kP6[4][6] = {{1312, 1696, 5569, 124, 8283, 5886},
                              {2329, 4135, 8307, 3736, 1004, 9991},
                              {2348, 1451, 3522, 2883, 3047, 6650},
                              {4047, 8828, 8732, 5743, 1091, 381}};

Eigen::VectorXd Vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(v.size());
  int i = 0;
  for (double e : v) out[i++] = e;
  return out;
}

}  // namespace

TestFunction Branin() {
  return {"branin",
          Vec({-5.0, 0.0}),
          Vec({10.0, 15.0}),
          BraninValue,
          nullptr,
          0.39788735772973816,
          Vec({std::numbers::pi, 2.275})};
}

TestFunction Hartmann3() {
  return {"hartmann3",
          Eigen::VectorXd::Zero(3),
          Eigen::VectorXd::Ones(3),
          [](const Eigen::VectorXd& x) { return HartmannValue<3>(kA3, kP3, x); },
          nullptr,
          -3.86278214782076,
          Vec({0.114614, 0.555649, 0.852547})};
}

TestFunction Hartmann6() {
  return {"hartmann6",
          Eigen::VectorXd::Zero(6),
          Eigen::VectorXd::Ones(6),
          [](const Eigen::VectorXd& x) { return HartmannValue<6>(kA6, kP6, x); },
          nullptr,
          -3.32236801141551,
          Vec({0.20168952, 0.15001069, 0.47687398, 0.27533243, 0.31165162, 0.65730054})};
}

TestFunction Ackley(int dim) {
  if (dim < 1) throw std::invalid_argument("ackley: dim " + std::to_string(dim) + " < 1");
  auto f = [](const Eigen::VectorXd& x) {
    const double n = static_cast<double>(x.size());
    const double sq = x.squaredNorm() / n;
    const double cs = (2.0 * std::numbers::pi * x.array()).cos().sum() / n;
    return -20.0 * std::exp(-0.2 * std::sqrt(sq)) - std::exp(cs) + 20.0 + std::numbers::e;
  };
  return {"ackley",
          Eigen::VectorXd::Constant(dim, -32.768),
          Eigen::VectorXd::Constant(dim, 32.768),
          f,
          nullptr,
          0.0,
          Eigen::VectorXd::Zero(dim)};
}

TestFunction Rosenbrock(int dim) {
  if (dim < 2) throw std::invalid_argument("rosenbrock: dim " + std::to_string(dim) + " < 2");
  auto f = [](const Eigen::VectorXd& x) {
    double s = 0.0;
    for (int i = 0; i + 1 < x.size(); ++i) {
      s += 100.0 * std::pow(x[i + 1] - x[i] * x[i], 2) + std::pow(1.0 - x[i], 2);
    }
    return s;
  };
  return {"rosenbrock",
          Eigen::VectorXd::Constant(dim, -2.048),
          Eigen::VectorXd::Constant(dim, 2.048),
          f,
          nullptr,
          0.0,
          Eigen::VectorXd::Ones(dim)};
}

TestFunction BraninDisk() {
  TestFunction t = Branin();
  t.name = "branin_disk";
  t.constraint = [](const Eigen::VectorXd& x) {
    return 16.0 - (x[0] - 2.5) * (x[0] - 2.5) - (x[1] - 7.5) * (x[1] - 7.5);
  };
  t.f_star = 1.7727822946017788;
  t.x_star = Vec({2.928691956407827, 3.5230384454320873});
  return t;
}

std::vector<std::string> TestFunctionNames() {
  return {"branin", "hartmann3", "hartmann6", "ackley", "rosenbrock", "branin_disk"};
}

TestFunction MakeTestFunction(const std::string& name, int dim) {
  if (name == "branin") return Branin();
  if (name == "hartmann3") return Hartmann3();
  if (name == "hartmann6") return Hartmann6();
  if (name == "ackley") return Ackley(dim);
  if (name == "rosenbrock") return Rosenbrock(dim);
  if (name == "branin_disk") return BraninDisk();
  std::string names;
  for (const std::string& n : TestFunctionNames()) names += (names.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown test function '" + name + "' (expected one of " + names +
                              ")");
}

}  // namespace springbok::design
