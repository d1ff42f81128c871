#include "design/gp.h"

#include <LBFGSB.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace springbok::design {
namespace {

constexpr double kSqrt5 = 2.2360679774997896964;

// Yeo-Johnson psi_lambda(t) (Yeo and Johnson, Biometrika 2000, eq. 2.1), with expm1/log1p so
// that lambda -> 0 and lambda -> 2 are continuous.
double YeoJohnson(double lambda, double t) {
  if (t >= 0.0) {
    const double l = std::log1p(t);
    return std::abs(lambda) < 1e-8 ? l : std::expm1(lambda * l) / lambda;
  }
  const double l = std::log1p(-t);
  const double mu = 2.0 - lambda;
  return std::abs(mu) < 1e-8 ? -l : -std::expm1(mu * l) / mu;
}

// d psi_lambda / dt.
double YeoJohnsonDerivative(double lambda, double t) {
  return t >= 0.0 ? std::exp((lambda - 1.0) * std::log1p(t))
                  : std::exp((1.0 - lambda) * std::log1p(-t));
}

void MeanAndScale(const Eigen::VectorXd& v, double* mean, double* scale) {
  *mean = v.mean();
  const double var = v.size() > 1 ? (v.array() - *mean).square().sum() / v.size() : 0.0;
  const double sd = std::sqrt(var);
  *scale = sd > 1e-12 * (1.0 + std::abs(*mean)) ? sd : 1.0;
}

// Profile log-likelihood of lambda for standardised t (Yeo and Johnson, eq. 3.1).
double YeoJohnsonProfileLikelihood(double lambda, const Eigen::VectorXd& t) {
  Eigen::VectorXd psi(t.size());
  double log_jacobian = 0.0;
  for (int i = 0; i < t.size(); ++i) {
    psi[i] = YeoJohnson(lambda, t[i]);
    log_jacobian += std::copysign(std::log1p(std::abs(t[i])), t[i]);
  }
  const double var = (psi.array() - psi.mean()).square().mean();
  return -0.5 * t.size() * std::log(std::max(var, 1e-300)) + (lambda - 1.0) * log_jacobian;
}

}  // namespace

double OutputTransform::Apply(double y) const {
  double t = (y - pre_mean) / pre_scale;
  if (yeo_johnson) t = YeoJohnson(lambda, t);
  return (t - mean) / scale;
}

double OutputTransform::Invert(double z) const {
  double t = z * scale + mean;
  if (yeo_johnson) {
    if (t >= 0.0) {
      t = std::abs(lambda) < 1e-8 ? std::expm1(t) : std::expm1(std::log1p(lambda * t) / lambda);
    } else {
      const double mu = 2.0 - lambda;
      t = std::abs(mu) < 1e-8 ? -std::expm1(-t) : -std::expm1(std::log1p(-mu * t) / mu);
    }
  }
  return t * pre_scale + pre_mean;
}

double OutputTransform::Derivative(double y) const {
  const double t = (y - pre_mean) / pre_scale;
  const double dpsi = yeo_johnson ? YeoJohnsonDerivative(lambda, t) : 1.0;
  return dpsi / (pre_scale * scale);
}

OutputTransform FitOutputTransform(const Eigen::VectorXd& y, bool power_transform) {
  if (y.size() == 0) throw std::invalid_argument("FitOutputTransform: no outputs");
  OutputTransform tr;
  MeanAndScale(y, &tr.pre_mean, &tr.pre_scale);
  const Eigen::VectorXd t = (y.array() - tr.pre_mean) / tr.pre_scale;
  Eigen::VectorXd psi = t;
  if (power_transform && y.size() >= 3 && (t.array() != 0.0).any()) {
    // Golden-section search for the lambda of largest profile likelihood on [-2, 4].
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double a = -2.0, b = 4.0;
    double c = b - g * (b - a), d = a + g * (b - a);
    double fc = YeoJohnsonProfileLikelihood(c, t), fd = YeoJohnsonProfileLikelihood(d, t);
    for (int it = 0; it < 40; ++it) {
      if (fc > fd) {
        b = d, d = c, fd = fc;
        c = b - g * (b - a);
        fc = YeoJohnsonProfileLikelihood(c, t);
      } else {
        a = c, c = d, fc = fd;
        d = a + g * (b - a);
        fd = YeoJohnsonProfileLikelihood(d, t);
      }
    }
    tr.yeo_johnson = true;
    tr.lambda = 0.5 * (a + b);
    for (int i = 0; i < t.size(); ++i) psi[i] = YeoJohnson(tr.lambda, t[i]);
  }
  MeanAndScale(psi, &tr.mean, &tr.scale);
  return tr;
}

double Matern52Kernel(const Eigen::VectorXd& theta, const Eigen::VectorXd& u,
                      const Eigen::VectorXd& v) {
  const int d = static_cast<int>(u.size());
  const double r2 = ((u - v).array() * (-theta.head(d).array()).exp()).square().sum();
  const double s = kSqrt5 * std::sqrt(r2);
  return std::exp(theta[d]) * (1.0 + s + s * s / 3.0) * std::exp(-s);
}

Eigen::MatrixXd CholeskyWithJitter(const Eigen::MatrixXd& a, double* jitter) {
  const int n = static_cast<int>(a.rows());
  *jitter = 0.0;
  Eigen::LLT<Eigen::MatrixXd> llt(a);
  if (llt.info() == Eigen::Success) return llt.matrixL();
  const double mean_diag = n > 0 ? std::abs(a.diagonal().mean()) : 1.0;
  for (double rel = 1e-10; rel <= 1.0001e-4; rel *= 10.0) {
    *jitter = rel * mean_diag;
    Eigen::MatrixXd b = a;
    b.diagonal().array() += *jitter;
    llt.compute(b);
    if (llt.info() == Eigen::Success) return llt.matrixL();
  }
  throw std::runtime_error(
      "GP Cholesky failed: the " + std::to_string(n) + " x " + std::to_string(n) +
      " kernel matrix is not positive definite even with jitter " + std::to_string(*jitter) +
      " (mean diagonal " + std::to_string(mean_diag) + "); check for NaN or duplicate inputs");
}

double LogMarginalLikelihood(const Eigen::MatrixXd& x, const Eigen::VectorXd& z,
                             const Eigen::VectorXd& known_noise, const Eigen::VectorXd& theta,
                             Eigen::VectorXd* grad) {
  const int d = static_cast<int>(x.rows());
  const int n = static_cast<int>(x.cols());
  const Eigen::ArrayXd inv_l2 = (-2.0 * theta.head(d).array()).exp();
  const double sf2 = std::exp(theta[d]);
  const double sn2 = std::exp(theta[d + 1]);
  // K, and g_ab = sf2 (5/3) (1 + s) exp(-s) with dk/dlog(l_j) = g_ab (u_aj - u_bj)^2 / l_j^2,
  // both filled in the lower triangle.
  Eigen::MatrixXd k(n, n);
  Eigen::MatrixXd g(grad ? n : 0, grad ? n : 0);
  for (int b = 0; b < n; ++b) {
    k(b, b) = sf2 + sn2 + (known_noise.size() ? known_noise[b] : 0.0);
    for (int a = b + 1; a < n; ++a) {
      double r2 = 0.0;
      for (int j = 0; j < d; ++j) {
        const double diff = x(j, a) - x(j, b);
        r2 += diff * diff * inv_l2[j];
      }
      const double s = kSqrt5 * std::sqrt(r2);
      const double e = std::exp(-s);
      k(a, b) = sf2 * (1.0 + s + s * s / 3.0) * e;
      if (grad) g(a, b) = sf2 * (5.0 / 3.0) * (1.0 + s) * e;
    }
  }
  double jitter = 0.0;
  const Eigen::MatrixXd l = CholeskyWithJitter(k.selfadjointView<Eigen::Lower>(), &jitter);
  const auto lower = l.triangularView<Eigen::Lower>();
  Eigen::VectorXd alpha = lower.solve(z);
  const double quad = alpha.squaredNorm();
  l.transpose().triangularView<Eigen::Upper>().solveInPlace(alpha);
  const double log_det_half = l.diagonal().array().log().sum();
  const double lml = -0.5 * quad - log_det_half - 0.5 * n * std::log(2.0 * std::numbers::pi);
  if (!grad) return lml;

  // dL/dtheta_p = 0.5 tr((alpha alpha^T - K^-1) dK/dtheta_p)  (R&W eq. 5.9).
  Eigen::MatrixXd w = Eigen::MatrixXd::Identity(n, n);
  lower.solveInPlace(w);
  l.transpose().triangularView<Eigen::Upper>().solveInPlace(w);  // w = K^-1
  w = alpha * alpha.transpose() - w;
  grad->setZero(d + 2);
  double trace_w = 0.0, sf2_term = 0.0;
  for (int b = 0; b < n; ++b) {
    trace_w += w(b, b);
    sf2_term += 0.5 * w(b, b) * sf2;
    for (int a = b + 1; a < n; ++a) {
      sf2_term += w(a, b) * k(a, b);  // off-diagonal pairs count twice, times 0.5
      const double wg = w(a, b) * g(a, b);
      for (int j = 0; j < d; ++j) {
        const double diff = x(j, a) - x(j, b);
        (*grad)[j] += wg * diff * diff * inv_l2[j];
      }
    }
  }
  (*grad)[d] = sf2_term;
  (*grad)[d + 1] = 0.5 * sn2 * trace_w;
  return lml;
}

double LogPrior(const GpOptions& o, const Eigen::VectorXd& theta, Eigen::VectorXd* grad) {
  const int d = static_cast<int>(theta.size()) - 2;
  double lp = 0.0;
  if (grad) grad->setZero(d + 2);
  auto term = [&](int p, double median, double sd) {
    const double dev = (theta[p] - std::log(median)) / sd;
    lp += -0.5 * dev * dev;
    if (grad) (*grad)[p] = -dev / sd;
  };
  // Priors are on log(l), log(sf2) and log(sn2) directly.
  for (int j = 0; j < d; ++j) term(j, o.lengthscale_prior_median, o.lengthscale_prior_log_sd);
  term(d, o.signal_var_prior_median, o.signal_var_prior_log_sd);
  term(d + 1, o.noise_var_prior_median, o.noise_var_prior_log_sd);
  return lp;
}

GpModel ConditionGp(const Eigen::MatrixXd& x, const Eigen::VectorXd& z,
                    const Eigen::VectorXd& known_noise, const OutputTransform& transform,
                    const Eigen::VectorXd& theta) {
  const int d = static_cast<int>(x.rows());
  const int n = static_cast<int>(x.cols());
  GpModel m;
  m.x = x;
  m.z = z;
  m.known_noise = known_noise.size() ? known_noise : Eigen::VectorXd::Zero(n);
  m.transform = transform;
  m.theta = theta;
  Eigen::MatrixXd k(n, n);
  for (int b = 0; b < n; ++b) {
    for (int a = b; a < n; ++a) k(a, b) = Matern52Kernel(theta, x.col(a), x.col(b));
    k(b, b) += std::exp(theta[d + 1]) + m.known_noise[b];
  }
  m.chol = CholeskyWithJitter(k.selfadjointView<Eigen::Lower>(), &m.jitter);
  const auto lower = m.chol.triangularView<Eigen::Lower>();
  m.alpha = lower.solve(z);
  m.chol.transpose().triangularView<Eigen::Upper>().solveInPlace(m.alpha);
  return m;
}

Eigen::VectorXd DefaultTheta(const GpOptions& o, int d) {
  Eigen::VectorXd theta(d + 2);
  theta.head(d).setConstant(std::log(o.lengthscale_prior_median));
  theta[d] = std::log(o.signal_var_prior_median);
  theta[d + 1] = std::log(o.noise_var_prior_median);
  return theta;
}

void TransformTargets(const GpData& data, const GpOptions& o, OutputTransform* tr,
                      Eigen::VectorXd* z, Eigen::VectorXd* known) {
  const int n = static_cast<int>(data.y.size());
  const bool noisy = data.noise_var.size() && (data.noise_var.array() > 0.0).any();
  *tr = FitOutputTransform(data.y, o.power_transform && !noisy);
  z->resize(n);
  known->resize(n);
  for (int i = 0; i < n; ++i) {
    (*z)[i] = tr->Apply(data.y[i]);
    const double dz = tr->Derivative(data.y[i]);
    (*known)[i] = data.noise_var.size() ? data.noise_var[i] * dz * dz : 0.0;
  }
}

GpModel ConditionGpOnData(const GpData& data, const GpOptions& options,
                          const Eigen::VectorXd& theta) {
  OutputTransform tr;
  Eigen::VectorXd z, known;
  TransformTargets(data, options, &tr, &z, &known);
  return ConditionGp(data.x, z, known, tr, theta);
}

GpModel FitGp(const GpData& data, const GpOptions& o, const Eigen::VectorXd& warm_theta,
              std::mt19937_64* rng) {
  const int d = static_cast<int>(data.x.rows());
  const int n = static_cast<int>(data.x.cols());
  if (n < 1 || data.y.size() != n || (data.noise_var.size() && data.noise_var.size() != n)) {
    throw std::invalid_argument("FitGp: " + std::to_string(n) + " inputs, " +
                                std::to_string(data.y.size()) + " outputs and " +
                                std::to_string(data.noise_var.size()) + " noise variances");
  }
  OutputTransform tr;
  Eigen::VectorXd z, known;
  TransformTargets(data, o, &tr, &z, &known);

  Eigen::VectorXd lb(d + 2), ub(d + 2);
  lb.head(d).setConstant(std::log(o.min_lengthscale));
  ub.head(d).setConstant(std::log(o.max_lengthscale));
  lb[d] = std::log(o.min_signal_var), ub[d] = std::log(o.max_signal_var);
  lb[d + 1] = std::log(o.min_noise_var), ub[d + 1] = std::log(o.max_noise_var);

  std::vector<Eigen::VectorXd> starts;
  if (warm_theta.size() == d + 2) starts.push_back(warm_theta);
  starts.push_back(DefaultTheta(o, d));
  std::normal_distribution<double> normal;
  for (int s = 0; s < o.num_random_starts; ++s) {
    Eigen::VectorXd t = DefaultTheta(o, d);
    for (int j = 0; j < d; ++j) t[j] += o.lengthscale_prior_log_sd * normal(*rng);
    t[d] += o.signal_var_prior_log_sd * normal(*rng);
    t[d + 1] += o.noise_var_prior_log_sd * normal(*rng);
    starts.push_back(t);
  }

  // Negative log posterior; remembers the best point it has seen, so that a line search that
  // gives up still leaves a usable optimum.
  Eigen::VectorXd best_theta;
  double best_value = std::numeric_limits<double>::infinity();
  Eigen::VectorXd prior_grad(d + 2);
  auto objective = [&](const Eigen::VectorXd& t, Eigen::VectorXd& grad) {
    const double value =
        -LogMarginalLikelihood(data.x, z, known, t, &grad) - LogPrior(o, t, &prior_grad);
    grad = -grad - prior_grad;
    if (value < best_value) best_value = value, best_theta = t;
    return value;
  };
  LBFGSpp::LBFGSBParam<double> param;
  param.max_iterations = o.max_iterations;
  param.epsilon = 1e-4;
  param.epsilon_rel = 1e-6;
  param.max_linesearch = 20;
  LBFGSpp::LBFGSBSolver<double> solver(param);
  for (Eigen::VectorXd t : starts) {
    t = t.cwiseMax(lb).cwiseMin(ub);
    double value = 0.0;
    try {
      solver.minimize(objective, t, value, lb, ub);
    } catch (const std::exception&) {
      // LBFGS++ throws when its line search gives up or the search direction stops descending
      // (flat or noisy objective); best_theta keeps the best point seen.
    }
  }
  if (best_theta.size() == 0) {
    throw std::runtime_error(
        "FitGp: the log marginal likelihood could not be evaluated at any of " +
        std::to_string(starts.size()) + " starts for " + std::to_string(n) + " points");
  }
  return ConditionGp(data.x, z, known, tr, best_theta);
}

void Predict(const GpModel& m, const Eigen::VectorXd& u, bool gradients, GpPrediction* out,
             GpWorkspace* work) {
  const int d = m.dim();
  const int n = m.size();
  const Eigen::ArrayXd inv_l2 = (-2.0 * m.theta.head(d).array()).exp();
  const double sf2 = std::exp(m.theta[d]);
  work->k.resize(n);
  if (gradients) work->dk.resize(n, d);
  for (int i = 0; i < n; ++i) {
    double r2 = 0.0;
    for (int j = 0; j < d; ++j) {
      const double diff = u[j] - m.x(j, i);
      r2 += diff * diff * inv_l2[j];
    }
    const double s = kSqrt5 * std::sqrt(r2);
    const double e = std::exp(-s);
    work->k[i] = sf2 * (1.0 + s + s * s / 3.0) * e;
    if (gradients) {
      // dk/du_j = -sf2 (5/3) (1 + s) exp(-s) (u_j - x_ij) / l_j^2.
      const double c = -sf2 * (5.0 / 3.0) * (1.0 + s) * e;
      for (int j = 0; j < d; ++j) work->dk(i, j) = c * (u[j] - m.x(j, i)) * inv_l2[j];
    }
  }
  const auto lower = m.chol.triangularView<Eigen::Lower>();
  out->mean = work->k.dot(m.alpha);
  work->v = lower.solve(work->k);
  out->variance = std::max(sf2 - work->v.squaredNorm(), 0.0);
  if (gradients) {
    out->d_mean.noalias() = work->dk.transpose() * m.alpha;
    m.chol.transpose().triangularView<Eigen::Upper>().solveInPlace(work->v);  // v = K^-1 k
    out->d_variance.noalias() = -2.0 * (work->dk.transpose() * work->v);
  }
}

void PredictMany(const GpModel& m, const Eigen::MatrixXd& u, Eigen::VectorXd* mean,
                 Eigen::VectorXd* variance) {
  const int d = m.dim();
  const int n = m.size();
  const int count = static_cast<int>(u.cols());
  const Eigen::ArrayXd inv_l2 = (-2.0 * m.theta.head(d).array()).exp();
  const double sf2 = std::exp(m.theta[d]);
  Eigen::MatrixXd k(n, count);
  for (int c = 0; c < count; ++c) {
    for (int i = 0; i < n; ++i) {
      double r2 = 0.0;
      for (int j = 0; j < d; ++j) {
        const double diff = u(j, c) - m.x(j, i);
        r2 += diff * diff * inv_l2[j];
      }
      const double s = kSqrt5 * std::sqrt(r2);
      k(i, c) = sf2 * (1.0 + s + s * s / 3.0) * std::exp(-s);
    }
  }
  *mean = k.transpose() * m.alpha;
  m.chol.triangularView<Eigen::Lower>().solveInPlace(k);
  *variance = (sf2 - k.colwise().squaredNorm().array()).max(0.0).matrix().transpose();
}

}  // namespace springbok::design
