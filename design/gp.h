// Gaussian-process regression for Bayesian optimisation (DESIGN.md section 6).
//
// Model (Rasmussen and Williams, "Gaussian Processes for Machine Learning", 2006, ch. 2 and 5):
//   z(u) ~ GP(0, k),   k(u, u') = sf2 * m(r),   m(r) = (1 + s + s^2 / 3) exp(-s),   s = sqrt(5) r,
//   r^2 = sum_j (u_j - u'_j)^2 / l_j^2                      (Matern-5/2 with ARD length-scales),
//   observations z_i = z(u_i) + e_i,  e_i ~ N(0, sn2 + v_i),
// where u lies in the unit cube [0, 1]^d (the caller maps its box there), z are the outputs after
// an optional Yeo-Johnson power transform and standardisation to zero mean and unit variance, sn2
// is a learned noise variance and v_i an optional known noise variance of observation i (for
// example the squared standard error of a Monte-Carlo estimate), carried into z units by the delta
// method.
//
// Hyperparameters theta = [log l_1, ..., log l_d, log sf2, log sn2] (d + 2) maximise the log
// marginal likelihood (R&W eq. 5.8) plus independent log-normal priors, by multi-start bounded
// L-BFGS (LBFGS++) with the analytic gradient of R&W eq. 5.9.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>

namespace springbok::design {

/// Bounds and log-normal priors of the hyperparameters, in unit-cube inputs and standardised
/// outputs, and the settings of the fit. Each prior is log(p) ~ N(log(median), log_sd^2).
struct GpOptions {
  double min_lengthscale = 0.01;  ///< lower bound of every l_j (unit cube).
  double max_lengthscale = 20.0;  ///< upper bound of every l_j (unit cube).
  double min_signal_var = 0.05;   ///< lower bound of sf2 (standardised units^2).
  double max_signal_var = 20.0;   ///< upper bound of sf2.
  double min_noise_var = 1e-6;    ///< lower bound of sn2; also keeps K well conditioned.
  double max_noise_var = 1.0;     ///< upper bound of sn2.
  double lengthscale_prior_median = 0.5;
  double lengthscale_prior_log_sd = 1.0;
  double signal_var_prior_median = 1.0;
  double signal_var_prior_log_sd = 1.0;
  double noise_var_prior_median = 1e-4;
  double noise_var_prior_log_sd = 3.0;
  /// Yeo-Johnson transform of the outputs before standardising. Not applied when known noise
  /// variances are given: through the transform's derivative they would become strongly
  /// heteroscedastic, and the transform fitted to noisy values overweights the noise.
  bool power_transform = true;
  int num_random_starts = 1;  ///< L-BFGS starts drawn from the priors, besides the warm start.
  int max_iterations = 40;    ///< L-BFGS iterations per start.
};

/// y -> z: optional Yeo-Johnson transform psi_lambda of (y - pre_mean) / pre_scale, then
/// standardisation (psi - mean) / scale. Monotone increasing, so minima of y are minima of z.
struct OutputTransform {
  bool yeo_johnson = false;
  double pre_mean = 0.0;
  double pre_scale = 1.0;
  double lambda = 1.0;
  double mean = 0.0;
  double scale = 1.0;

  /// z(y).
  double Apply(double y) const;
  /// dz/dy at y (> 0).
  double Derivative(double y) const;
  /// y(z), the inverse of Apply.
  double Invert(double z) const;
};

/// Fits the transform to outputs y (n >= 1): lambda maximises the Gaussian profile likelihood of
/// the transformed values (golden-section search on [-2, 4]) when power_transform is set.
OutputTransform FitOutputTransform(const Eigen::VectorXd& y, bool power_transform);

/// A GP conditioned on data with fixed hyperparameters: everything needed to predict.
struct GpModel {
  Eigen::MatrixXd x;            ///< inputs in the unit cube (d x n), one column per point.
  Eigen::VectorXd z;            ///< transformed standardised outputs (n).
  Eigen::VectorXd known_noise;  ///< known noise variances in z units (n), 0 if none.
  OutputTransform transform;    ///< y -> z.
  Eigen::VectorXd theta;        ///< [log l (d), log sf2, log sn2] (d + 2).
  Eigen::MatrixXd chol;         ///< lower Cholesky factor L of K + jitter I (n x n).
  Eigen::VectorXd alpha;        ///< K^-1 z (n).
  double jitter = 0.0;          ///< diagonal jitter that made K factorisable (z units^2).

  int dim() const { return static_cast<int>(x.rows()); }
  int size() const { return static_cast<int>(x.cols()); }
};

/// k(u, u') for hyperparameters theta (d + 2); u, u' in the unit cube (d).
double Matern52Kernel(const Eigen::VectorXd& theta, const Eigen::VectorXd& u,
                      const Eigen::VectorXd& v);

/// Lower Cholesky factor of the symmetric matrix a (n x n). On failure adds jitter
/// 1e-10 * mean(diag a), multiplied by 10 per attempt up to 1e-4 * mean(diag a); *jitter receives
/// what was added. Throws std::runtime_error naming n and the largest jitter when all fail.
Eigen::MatrixXd CholeskyWithJitter(const Eigen::MatrixXd& a, double* jitter);

/// log p(z | x, theta) (R&W eq. 5.8) and, if grad is non-null, its gradient wrt theta (eq. 5.9)
/// (d + 2). x is d x n, z and known_noise are n (known_noise may be empty: no known noise).
double LogMarginalLikelihood(const Eigen::MatrixXd& x, const Eigen::VectorXd& z,
                             const Eigen::VectorXd& known_noise, const Eigen::VectorXd& theta,
                             Eigen::VectorXd* grad);

/// Sum of the log prior densities of theta under options (up to a constant) and its gradient.
double LogPrior(const GpOptions& options, const Eigen::VectorXd& theta, Eigen::VectorXd* grad);

/// Conditions the GP on (x, z) with fixed theta. Throws if the Cholesky fails.
GpModel ConditionGp(const Eigen::MatrixXd& x, const Eigen::VectorXd& z,
                    const Eigen::VectorXd& known_noise, const OutputTransform& transform,
                    const Eigen::VectorXd& theta);

/// Training data in raw units.
struct GpData {
  Eigen::MatrixXd x;          ///< inputs in the unit cube (d x n).
  Eigen::VectorXd y;          ///< outputs (n), finite.
  Eigen::VectorXd noise_var;  ///< known noise variances of y (n, y units^2), or empty.
};

/// The output transform of the data under options (see power_transform), the transformed
/// targets z (n) and the known noise variances in z units (n, delta method: v_i (dz/dy)^2).
void TransformTargets(const GpData& data, const GpOptions& options, OutputTransform* transform,
                      Eigen::VectorXd* z, Eigen::VectorXd* known_noise);

/// TransformTargets, then ConditionGp with the given theta.
GpModel ConditionGpOnData(const GpData& data, const GpOptions& options,
                          const Eigen::VectorXd& theta);

/// Fits the output transform, then theta by maximising log p(z | x, theta) + LogPrior(theta)
/// from warm_theta (if non-empty), the prior medians and options.num_random_starts draws from the
/// priors (using rng), and conditions the GP on the data with the best theta found.
GpModel FitGp(const GpData& data, const GpOptions& options, const Eigen::VectorXd& warm_theta,
              std::mt19937_64* rng);

/// Theta at the prior medians for dimension d.
Eigen::VectorXd DefaultTheta(const GpOptions& options, int d);

/// Posterior of z at one input, with gradients wrt the input when requested.
struct GpPrediction {
  double mean = 0.0;           ///< E[z(u) | data].
  double variance = 0.0;       ///< Var[z(u) | data] of the latent function (no noise), >= 0.
  Eigen::VectorXd d_mean;      ///< d mean / du (d), filled when gradients are requested.
  Eigen::VectorXd d_variance;  ///< d variance / du (d).
};

/// Scratch space for Predict; reusing it across calls avoids allocations.
struct GpWorkspace {
  Eigen::VectorXd k;   // k(u, x_i) (n)
  Eigen::VectorXd v;   // L^-1 k (n)
  Eigen::MatrixXd dk;  // d k(u, x_i) / du (n x d)
};

/// Posterior mean m(u) = k^T alpha and variance s2(u) = sf2 - k^T K^-1 k at u (d) (R&W eq. 2.25
/// and 2.26); with gradients dm/du = dk^T alpha, ds2/du = -2 dk^T K^-1 k if gradients is set.
void Predict(const GpModel& model, const Eigen::VectorXd& u, bool gradients, GpPrediction* out,
             GpWorkspace* work);

/// Posterior means and latent variances at the columns of u (d x m), without gradients.
void PredictMany(const GpModel& model, const Eigen::MatrixXd& u, Eigen::VectorXd* mean,
                 Eigen::VectorXd* variance);

}  // namespace springbok::design
