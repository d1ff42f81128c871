#include "design/acquisition.h"

#include <LBFGSB.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "design/sobol.h"

namespace springbok::design {
namespace {

constexpr double kLogSqrt2Pi = 0.91893853320467274178;  // log(sqrt(2 pi))

// For t < -1: M = Phi(t) / phi(t) and R = h(t) / phi(t) = 1 + t M, both positive.
void MillsRatios(double t, double* m, double* r) {
  if (t >= -30.0) {
    // erfcx(x) = exp(x^2) erfc(x) with x = -t / sqrt(2) <= 21.3: no overflow or underflow.
    const double x = -t / std::numbers::sqrt2;
    *m = std::sqrt(std::numbers::pi / 2.0) * std::exp(x * x) * std::erfc(x);
    *r = 1.0 + t * *m;
    return;
  }
  // Asymptotic series in 1 / t^2 (Abramowitz and Stegun 7.1.23); at |t| > 30 the ninth term is
  // below 1e-16 of the first, so eight terms reach double precision.
  const double inv_t2 = 1.0 / (t * t);
  double term = 1.0;  // (2k - 1)!! / t^2k with sign (-1)^k, k = 0
  double sum_m = 1.0, sum_r = 0.0;
  for (int k = 1; k <= 8; ++k) {
    term *= -(2.0 * k - 1.0) * inv_t2;
    sum_m += term;
    sum_r -= term;
  }
  *m = sum_m / -t;
  *r = sum_r;
}

}  // namespace

double LogH(double t, double* dlogh_dt) {
  if (t > -1.0) {
    const double cdf = 0.5 * std::erfc(-t / std::numbers::sqrt2);
    const double pdf = std::exp(-0.5 * t * t - kLogSqrt2Pi);
    const double h = pdf + t * cdf;
    if (dlogh_dt) *dlogh_dt = cdf / h;
    return std::log(h);
  }
  double m = 0.0, r = 0.0;
  MillsRatios(t, &m, &r);
  if (dlogh_dt) *dlogh_dt = m / r;
  return -0.5 * t * t - kLogSqrt2Pi + std::log(r);
}

double LogExpectedImprovement(double mean, double sd, double best, double* d_mean, double* d_sd) {
  const double t = (best - mean) / sd;
  double dlogh = 0.0;
  const double value = std::log(sd) + LogH(t, &dlogh);
  // dt/dmean = -1 / sd, dt/dsd = -t / sd.
  if (d_mean) *d_mean = -dlogh / sd;
  if (d_sd) *d_sd = (1.0 - t * dlogh) / sd;
  return value;
}

double Acquisition(const GpModel& model, const AcquisitionParams& params, const Eigen::VectorXd& u,
                   Eigen::VectorXd* grad, GpWorkspace* work) {
  GpPrediction p;
  Predict(model, u, grad != nullptr, &p, work);
  const bool floored = p.variance < kMinAcquisitionVariance;
  const double sd = std::sqrt(std::max(p.variance, kMinAcquisitionVariance));
  double da_dmean = 0.0, da_dsd = 0.0, value = 0.0;
  if (params.kind == AcquisitionKind::kLogEi) {
    value = LogExpectedImprovement(p.mean, sd, params.incumbent, &da_dmean, &da_dsd);
  } else {
    value = -p.mean + params.ucb_beta * sd;
    da_dmean = -1.0;
    da_dsd = params.ucb_beta;
  }
  if (grad) {
    // ds/du = (ds2/du) / (2 s), zero where the variance is floored.
    *grad = da_dmean * p.d_mean;
    if (!floored) *grad += (da_dsd / (2.0 * sd)) * p.d_variance;
  }
  return value;
}

double NoisyIncumbent(const GpModel& model, const Eigen::MatrixXd& points) {
  if (points.cols() == 0) throw std::invalid_argument("NoisyIncumbent: no points");
  Eigen::VectorXd mean, var;
  PredictMany(model, points, &mean, &var);
  return mean.minCoeff();
}

AcquisitionOptimum MaximizeAcquisition(const GpModel& model, const AcquisitionParams& params,
                                       const UnitFeasibility& feasible,
                                       const Eigen::MatrixXd& local_centres,
                                       const Eigen::MatrixXd& avoid,
                                       const Eigen::VectorXd& avoid_radius,
                                       const AcquisitionOptimizerOptions& o, std::uint64_t seed) {
  if (avoid_radius.size() != avoid.cols()) {
    throw std::invalid_argument("MaximizeAcquisition: " + std::to_string(avoid.cols()) +
                                " points to avoid but " + std::to_string(avoid_radius.size()) +
                                " radii");
  }
  const int d = model.dim();
  auto is_feasible = [&](const Eigen::VectorXd& u) { return !feasible || feasible(u); };
  auto far_enough = [&](const Eigen::VectorXd& u) {
    for (int i = 0; i < avoid.cols(); ++i) {
      if ((avoid.col(i) - u).norm() < avoid_radius[i]) return false;
    }
    return true;
  };

  // Candidates: scrambled Sobol over the cube, then Gaussian steps around the local centres.
  std::mt19937_64 rng(seed);
  const int num_local = local_centres.cols() > 0 ? o.num_local : 0;
  Eigen::MatrixXd cand(d, o.num_candidates + num_local);
  cand.leftCols(o.num_candidates) = ScrambledSobol(d, rng()).Points(0, o.num_candidates);
  std::normal_distribution<double> normal(0.0, o.local_scale);
  for (int c = 0; c < num_local; ++c) {
    const Eigen::VectorXd& centre = local_centres.col(c % local_centres.cols());
    for (int j = 0; j < d; ++j) {
      cand(j, o.num_candidates + c) = std::clamp(centre[j] + normal(rng), 0.0, 1.0);
    }
  }
  std::vector<int> keep;
  for (int c = 0; c < cand.cols(); ++c) {
    if (is_feasible(cand.col(c)) && far_enough(cand.col(c))) keep.push_back(c);
  }
  if (keep.empty()) {
    throw std::runtime_error("MaximizeAcquisition: none of " + std::to_string(cand.cols()) +
                             " candidates is feasible and outside the avoided balls");
  }
  Eigen::MatrixXd feasible_cand(d, keep.size());
  for (std::size_t i = 0; i < keep.size(); ++i) feasible_cand.col(i) = cand.col(keep[i]);

  // Score all candidates with one batched prediction.
  Eigen::VectorXd mean, var;
  PredictMany(model, feasible_cand, &mean, &var);
  Eigen::VectorXd score(keep.size());
  for (int i = 0; i < score.size(); ++i) {
    const double sd = std::sqrt(std::max(var[i], kMinAcquisitionVariance));
    score[i] = params.kind == AcquisitionKind::kLogEi
                   ? LogExpectedImprovement(mean[i], sd, params.incumbent, nullptr, nullptr)
                   : -mean[i] + params.ucb_beta * sd;
  }
  std::vector<int> order(score.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return score[a] > score[b]; });
  // Starts: the best candidates that are at least start_separation apart, so that the refined
  // starts explore different basins rather than one.
  std::vector<int> starts;
  for (std::size_t i = 0; i < order.size() && static_cast<int>(starts.size()) < o.num_starts; ++i) {
    bool separate = true;
    for (int s : starts) {
      separate &= (feasible_cand.col(order[i]) - feasible_cand.col(s)).norm() >= o.start_separation;
    }
    if (separate) starts.push_back(order[i]);
  }

  AcquisitionOptimum best{feasible_cand.col(order[0]), score[order[0]]};
  GpWorkspace work;
  LBFGSpp::LBFGSBParam<double> param;
  param.max_iterations = o.max_iterations;
  param.epsilon = 1e-6;
  param.epsilon_rel = 1e-8;
  LBFGSpp::LBFGSBSolver<double> solver(param);
  const Eigen::VectorXd lb = Eigen::VectorXd::Zero(d), ub = Eigen::VectorXd::Ones(d);
  auto allowed = [&](const Eigen::VectorXd& v) { return is_feasible(v) && far_enough(v); };
  // The objective remembers the best allowed point it visits: line searches that cross the
  // constraint still leave their best feasible iterate.
  Eigen::VectorXd seen_u;
  double seen_value = -std::numeric_limits<double>::infinity();
  auto objective = [&](const Eigen::VectorXd& u, Eigen::VectorXd& grad) {
    const double a = Acquisition(model, params, u, &grad, &work);
    grad = -grad;
    if (a > seen_value && allowed(u)) seen_value = a, seen_u = u;
    return -a;
  };
  for (int s : starts) {
    Eigen::VectorXd start = feasible_cand.col(s);
    seen_u = start;
    seen_value = score[s];
    // A refined point that left the allowed set is pulled back along the segment from its start
    // by bisection, and refined again from there: up to kRounds times, which lets the search slide
    // along a constraint boundary.
    constexpr int kRounds = 3;
    for (int round = 0; round < kRounds; ++round) {
      Eigen::VectorXd u = start;
      double value = 0.0;
      try {
        solver.minimize(objective, u, value, lb, ub);
      } catch (const std::exception&) {
        // LBFGS++ gave up (line search failed or the direction stopped descending); seen_u holds
        // the best allowed point it visited.
        break;
      }
      if (allowed(u)) break;
      double lo = 0.0, hi = 1.0;
      for (int it = 0; it < 30; ++it) {
        const double mid = 0.5 * (lo + hi);
        (allowed(start + mid * (u - start)) ? lo : hi) = mid;
      }
      const Eigen::VectorXd pulled = start + lo * (u - start);
      Eigen::VectorXd unused(d);
      objective(pulled, unused);  // records pulled if it is the best so far
      if ((pulled - start).norm() < 1e-6) break;
      start = pulled;
    }
    if (seen_value > best.value) best = {seen_u, seen_value};
  }
  // Polish under a constraint: gradient steps stop where the constraint cuts them off, so a
  // shrinking random search around the best point slides it along the boundary.
  if (feasible) {
    for (double scale = 0.02; scale > 1e-4; scale *= 0.5) {
      std::normal_distribution<double> step(0.0, scale);
      for (int trial = 0; trial < o.num_polish_trials; ++trial) {
        Eigen::VectorXd u = best.u;
        for (int j = 0; j < d; ++j) u[j] = std::clamp(u[j] + step(rng), 0.0, 1.0);
        if (!allowed(u)) continue;
        const double a = Acquisition(model, params, u, nullptr, &work);
        if (a > best.value) best = {u, a};
      }
    }
  }
  return best;
}

}  // namespace springbok::design
