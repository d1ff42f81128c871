#include "design/bayes_opt.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace springbok::design {
namespace {

// Number of Sobol points tried per initial design before the constraint is declared unsatisfiable.
constexpr int kMaxInfeasibleDraws = 100000;
// Feasible observed points, best by posterior mean, used as centres of local candidates.
constexpr int kNumLocalCentres = 3;

std::string FormatVector(const Eigen::VectorXd& v) {
  std::string s = "[";
  char buf[32];
  for (int i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof(buf), "%s%.6g", i ? ", " : "", v[i]);
    s += buf;
  }
  return s + "]";
}

// Doubles are stored as C99 hexadecimal floats, which round-trip exactly.
std::string Hex(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%a", v);
  return buf;
}

int ResolvedNumInitial(const BayesOptOptions& o) {
  return o.num_initial > 0 ? o.num_initial : std::max(5, 2 * static_cast<int>(o.lower.size()));
}

BayesOptOptions Validated(BayesOptOptions o) {
  const int d = static_cast<int>(o.lower.size());
  if (d < 1 || o.upper.size() != d) {
    throw std::invalid_argument("BayesOpt: lower has " + std::to_string(d) + " entries and upper " +
                                std::to_string(o.upper.size()) + "; need the same number >= 1");
  }
  for (int i = 0; i < d; ++i) {
    if (!std::isfinite(o.lower[i]) || !std::isfinite(o.upper[i]) || !(o.lower[i] < o.upper[i])) {
      throw std::invalid_argument("BayesOpt: bound " + std::to_string(i) + " is [" +
                                  std::to_string(o.lower[i]) + ", " + std::to_string(o.upper[i]) +
                                  "]; need finite lower < upper");
    }
  }
  if (o.num_initial < 0) {
    throw std::invalid_argument("BayesOpt: num_initial " + std::to_string(o.num_initial) + " < 0");
  }
  o.num_initial = ResolvedNumInitial(o);
  return o;
}

}  // namespace

BayesOpt::BayesOpt(BayesOptOptions options)
    : options_(Validated(std::move(options))),
      sobol_(static_cast<int>(options_.lower.size()), options_.seed),
      rng_(options_.seed ^ 0x5bd1e995a3c2f17dULL) {}

Eigen::VectorXd BayesOpt::ToUnit(const Eigen::VectorXd& x) const {
  return ((x - options_.lower).array() / (options_.upper - options_.lower).array()).matrix();
}

Eigen::VectorXd BayesOpt::FromUnit(const Eigen::VectorXd& u) const {
  return (options_.lower.array() + u.array() * (options_.upper - options_.lower).array()).matrix();
}

bool BayesOpt::Feasible(const Eigen::VectorXd& x) const {
  return !options_.constraint || options_.constraint(x) >= 0.0;
}

GpData BayesOpt::UnitData() const {
  const int n = static_cast<int>(observations_.size());
  GpData data;
  data.x.resize(dim(), n);
  data.y.resize(n);
  data.noise_var.resize(n);
  for (int i = 0; i < n; ++i) {
    data.x.col(i) = ToUnit(observations_[i].x);
    data.y[i] = observations_[i].y;
    data.noise_var[i] = observations_[i].noise_var;
  }
  return data;
}

std::vector<Eigen::VectorXd> BayesOpt::Ask(int q) {
  if (q < 1) throw std::invalid_argument("BayesOpt::Ask: q = " + std::to_string(q) + " < 1");
  std::vector<Eigen::VectorXd> out;
  const int n = static_cast<int>(observations_.size());
  if (n < options_.num_initial || n < 2) {
    // Initial design: the next feasible points of the scrambled Sobol sequence.
    for (int draws = 0; static_cast<int>(out.size()) < q; ++draws) {
      if (draws >= kMaxInfeasibleDraws) {
        throw std::runtime_error("BayesOpt::Ask: no feasible design among " +
                                 std::to_string(kMaxInfeasibleDraws) +
                                 " Sobol points; is the constraint satisfiable in the box?");
      }
      const Eigen::VectorXd x = FromUnit(sobol_.Points(sobol_index_++, 1).col(0));
      if (Feasible(x)) out.push_back(x);
    }
    return out;
  }

  const GpData data = UnitData();
  GpModel model = FitGp(data, options_.gp, theta_, &rng_);
  theta_ = model.theta;

  // Feasible observed points: the incumbent and the local centres come from them.
  std::vector<int> feasible_idx;
  for (int i = 0; i < n; ++i) {
    if (Feasible(observations_[i].x)) feasible_idx.push_back(i);
  }
  if (feasible_idx.empty()) {
    for (int i = 0; i < n; ++i) feasible_idx.push_back(i);  // nothing feasible seen: explore
  }
  Eigen::MatrixXd feasible_u(dim(), feasible_idx.size());
  for (std::size_t i = 0; i < feasible_idx.size(); ++i) {
    feasible_u.col(i) = data.x.col(feasible_idx[i]);
  }
  Eigen::VectorXd mean, var;
  PredictMany(model, feasible_u, &mean, &var);
  std::vector<int> order(mean.size());
  for (int i = 0; i < mean.size(); ++i) order[i] = i;
  const int num_centres = std::min<int>(kNumLocalCentres, order.size());
  std::partial_sort(order.begin(), order.begin() + num_centres, order.end(),
                    [&](int a, int b) { return mean[a] < mean[b]; });
  Eigen::MatrixXd centres(dim(), num_centres);
  for (int c = 0; c < num_centres; ++c) centres.col(c) = feasible_u.col(order[c]);

  AcquisitionParams params;
  params.kind = options_.acquisition;
  params.ucb_beta = options_.ucb_beta;
  params.incumbent = mean[order[0]];
  UnitFeasibility unit_feasible;
  if (options_.constraint) {
    unit_feasible = [this](const Eigen::VectorXd& u) { return Feasible(FromUnit(u)); };
  }

  Eigen::MatrixXd avoid = data.x;
  Eigen::VectorXd radius = Eigen::VectorXd::Constant(n, options_.min_distance);
  for (int k = 0; k < q; ++k) {
    const AcquisitionOptimum best = MaximizeAcquisition(model, params, unit_feasible, centres,
                                                        avoid, radius, options_.optimizer, rng_());
    out.push_back(FromUnit(best.u));
    avoid.conservativeResize(Eigen::NoChange, avoid.cols() + 1);
    avoid.col(avoid.cols() - 1) = best.u;
    radius.conservativeResize(radius.size() + 1);
    radius[radius.size() - 1] = options_.batch_separation;
    if (k + 1 < q) {
      // Kriging believer: condition on the posterior mean at the pick, same hyperparameters.
      GpWorkspace work;
      GpPrediction p;
      Predict(model, best.u, false, &p, &work);
      Eigen::VectorXd z(model.size() + 1), known(model.size() + 1);
      z << model.z, p.mean;
      known << model.known_noise, 0.0;
      model = ConditionGp(avoid, z, known, model.transform, model.theta);
    }
  }
  return out;
}

void BayesOpt::Tell(const Eigen::VectorXd& x, double y, double noise_var) {
  if (x.size() != dim()) {
    throw std::invalid_argument("BayesOpt::Tell: design " + FormatVector(x) + " has " +
                                std::to_string(x.size()) + " entries, expected " +
                                std::to_string(dim()));
  }
  for (int i = 0; i < dim(); ++i) {
    const double tol = 1e-9 * (options_.upper[i] - options_.lower[i]);
    if (!(x[i] >= options_.lower[i] - tol && x[i] <= options_.upper[i] + tol)) {
      throw std::invalid_argument("BayesOpt::Tell: design " + FormatVector(x) + " entry " +
                                  std::to_string(i) + " lies outside [" +
                                  std::to_string(options_.lower[i]) + ", " +
                                  std::to_string(options_.upper[i]) + "]");
    }
  }
  if (!std::isfinite(y)) {
    throw std::invalid_argument("BayesOpt::Tell: objective value " + std::to_string(y) +
                                " at design " + FormatVector(x) + " is not finite");
  }
  if (!std::isfinite(noise_var) || noise_var < 0.0) {
    throw std::invalid_argument("BayesOpt::Tell: noise variance " + std::to_string(noise_var) +
                                " at design " + FormatVector(x) + " is not finite and >= 0");
  }
  observations_.push_back({x.cwiseMax(options_.lower).cwiseMin(options_.upper), y, noise_var});
}

Recommendation BayesOpt::Recommend() const {
  const int n = static_cast<int>(observations_.size());
  const GpData data = UnitData();
  Eigen::VectorXd mean = data.y;
  OutputTransform tr;
  if (n >= 2) {
    // Condition on all data with the last fitted hyperparameters (no refit: Recommend is const).
    const Eigen::VectorXd theta = theta_.size() ? theta_ : DefaultTheta(options_.gp, dim());
    const GpModel model = ConditionGpOnData(data, options_.gp, theta);
    tr = model.transform;
    Eigen::VectorXd var;
    PredictMany(model, data.x, &mean, &var);
  }
  Recommendation best;
  for (int i = 0; i < n; ++i) {
    if (!Feasible(observations_[i].x)) continue;
    if (best.index < 0 || mean[i] < mean[best.index]) best.index = i;
  }
  if (best.index < 0) {
    throw std::runtime_error("BayesOpt::Recommend: none of the " + std::to_string(n) +
                             " evaluated designs is feasible");
  }
  best.x = observations_[best.index].x;
  best.y = observations_[best.index].y;
  best.mean = n >= 2 ? tr.Invert(mean[best.index]) : best.y;
  return best;
}

void BayesOpt::Save(const std::string& path) const {
  std::ostringstream s;
  s << "springbok-bayes-opt 1\n";
  s << "dim " << dim() << "\n";
  s << "lower";
  for (int i = 0; i < dim(); ++i) s << " " << Hex(options_.lower[i]);
  s << "\nupper";
  for (int i = 0; i < dim(); ++i) s << " " << Hex(options_.upper[i]);
  s << "\nseed " << options_.seed << "\n";
  s << "num_initial " << options_.num_initial << "\n";
  s << "sobol_index " << sobol_index_ << "\n";
  s << "rng " << rng_ << "\n";
  s << "theta " << theta_.size();
  for (int i = 0; i < theta_.size(); ++i) s << " " << Hex(theta_[i]);
  s << "\nobservations " << observations_.size() << "\n";
  for (const Observation& o : observations_) {
    for (int i = 0; i < dim(); ++i) s << Hex(o.x[i]) << " ";
    s << Hex(o.y) << " " << Hex(o.noise_var) << "\n";
  }
  s << "end\n";
  const std::string text = s.str();
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw std::runtime_error("BayesOpt::Save: cannot open " + tmp + " for writing");
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("BayesOpt::Save: writing " + path + " failed");
  }
}

BayesOpt BayesOpt::Load(const std::string& path, BayesOptOptions options) {
  BayesOpt bo(std::move(options));
  std::ifstream in(path);
  if (!in) throw std::runtime_error("BayesOpt::Load: cannot open " + path);
  auto fail = [&](const std::string& key, const std::string& why) {
    return std::runtime_error("BayesOpt::Load: " + path + ": key '" + key + "': " + why);
  };
  auto expect_key = [&](const std::string& key) {
    std::string k;
    if (!(in >> k) || k != key) throw fail(key, "missing (found '" + k + "')");
  };
  auto read_double = [&](const std::string& key) {
    std::string token;
    if (!(in >> token)) throw fail(key, "truncated");
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size()) throw fail(key, "'" + token + "' is not a number");
    return v;
  };
  auto read_int = [&](const std::string& key) {
    long long v = 0;
    if (!(in >> v)) throw fail(key, "not an integer");
    return v;
  };
  std::string magic;
  int version = 0;
  if (!(in >> magic >> version) || magic != "springbok-bayes-opt" || version != 1) {
    throw fail("springbok-bayes-opt", "not a BayesOpt state file of version 1");
  }
  expect_key("dim");
  const long long d = read_int("dim");
  if (d != bo.dim()) {
    throw fail("dim", std::to_string(d) + " but the options have " + std::to_string(bo.dim()));
  }
  for (const char* key : {"lower", "upper"}) {
    expect_key(key);
    const Eigen::VectorXd& want =
        std::string(key) == "lower" ? bo.options_.lower : bo.options_.upper;
    for (int i = 0; i < d; ++i) {
      const double v = read_double(key);
      if (v != want[i]) {
        throw fail(key, "entry " + std::to_string(i) + " is " + std::to_string(v) +
                            " but the options have " + std::to_string(want[i]));
      }
    }
  }
  expect_key("seed");
  unsigned long long seed = 0;
  if (!(in >> seed) || seed != bo.options_.seed) {
    throw fail("seed", std::to_string(seed) + " differs from the options' seed " +
                           std::to_string(bo.options_.seed));
  }
  expect_key("num_initial");
  const long long num_initial = read_int("num_initial");
  if (num_initial != bo.options_.num_initial) {
    throw fail("num_initial", std::to_string(num_initial) + " but the options have " +
                                  std::to_string(bo.options_.num_initial));
  }
  expect_key("sobol_index");
  bo.sobol_index_ = read_int("sobol_index");
  expect_key("rng");
  if (!(in >> bo.rng_)) throw fail("rng", "unreadable generator state");
  expect_key("theta");
  const long long num_theta = read_int("theta");
  if (num_theta != 0 && num_theta != d + 2) {
    throw fail("theta",
               std::to_string(num_theta) + " values, expected 0 or " + std::to_string(d + 2));
  }
  bo.theta_.resize(num_theta);
  for (int i = 0; i < num_theta; ++i) bo.theta_[i] = read_double("theta");
  expect_key("observations");
  const long long n = read_int("observations");
  if (n < 0) throw fail("observations", std::to_string(n) + " < 0");
  for (long long k = 0; k < n; ++k) {
    Eigen::VectorXd x(d);
    for (int i = 0; i < d; ++i) x[i] = read_double("observations");
    const double y = read_double("observations");
    const double noise_var = read_double("observations");
    try {
      bo.Tell(x, y, noise_var);
    } catch (const std::invalid_argument& e) {
      throw fail("observations", "row " + std::to_string(k) + ": " + e.what());
    }
  }
  expect_key("end");
  return bo;
}

}  // namespace springbok::design
