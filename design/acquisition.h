// Acquisition functions and their optimiser, for minimising an objective modelled by a GpModel.
//
// All quantities live in the GP's space: inputs u in the unit cube, outputs z (transformed and
// standardised, so that smaller is better). With posterior mean m(u) and latent standard deviation
// s(u), and an incumbent z* (the smallest posterior mean over the evaluated points: a noisy
// incumbent that a lucky noisy observation cannot drag down):
//   log EI(u) = log s + log h(t),   t = (z* - m) / s,   h(t) = phi(t) + t Phi(t),
// computed without underflow for any t (Ament et al., "Unexpected improvements to expected
// improvement for Bayesian optimization", NeurIPS 2023, sec. 4.1 and eq. 9), and
//   UCB(u) = -m(u) + beta s(u)   (the lower confidence bound of z, negated so that larger is
//   better).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "design/gp.h"

namespace springbok::design {

/// log h(t) with h(t) = phi(t) + t Phi(t) = E[max(t + N(0, 1), 0)], finite for every finite t, and
/// d log h / dt = Phi(t) / h(t) if dlogh_dt is non-null. For t < -1 it uses
/// h(t) = phi(t) (1 + t M(t)), with the Mills ratio M(t) = Phi(t) / phi(t) from erfc for t >= -30
/// and from its asymptotic series below (where 1 + t M(t) = sum_k>=1 (-1)^(k+1) (2k-1)!! / t^2k).
double LogH(double t, double* dlogh_dt);

/// log EI of a minimisation at a point with posterior mean `mean` and standard deviation sd > 0,
/// for incumbent `best`; partial derivatives wrt mean and sd if the pointers are non-null.
double LogExpectedImprovement(double mean, double sd, double best, double* d_mean, double* d_sd);

enum class AcquisitionKind { kLogEi, kUcb };

struct AcquisitionParams {
  AcquisitionKind kind = AcquisitionKind::kLogEi;
  double incumbent = 0.0;  ///< z* for log EI (z units).
  double ucb_beta = 2.0;   ///< beta of UCB (standard deviations).
};

/// Smallest latent variance used in the acquisitions (z units^2): keeps log s finite at the data.
inline constexpr double kMinAcquisitionVariance = 1e-12;

/// The acquisition a(u) (larger is better) at u (d) and, if grad is non-null, da/du (d).
double Acquisition(const GpModel& model, const AcquisitionParams& params, const Eigen::VectorXd& u,
                   Eigen::VectorXd* grad, GpWorkspace* work);

/// min_i m(points_i) over the columns of points (d x m, m >= 1): the noisy incumbent z*.
double NoisyIncumbent(const GpModel& model, const Eigen::MatrixXd& points);

/// Known constraint in the unit cube: true where the point is feasible.
using UnitFeasibility = std::function<bool(const Eigen::VectorXd& u)>;

struct AcquisitionOptimizerOptions {
  int num_candidates = 1024;      ///< scrambled Sobol candidates scored over the whole cube.
  int num_local = 256;            ///< candidates drawn around the local centres.
  double local_scale = 0.05;      ///< standard deviation of the local candidates (unit cube).
  int num_starts = 4;             ///< best candidates refined by bounded L-BFGS.
  double start_separation = 0.1;  ///< smallest distance between two starts (unit cube).
  int max_iterations = 25;        ///< L-BFGS iterations per start.
  int num_polish_trials = 16;     ///< random steps per scale of the polish under a constraint.
};

struct AcquisitionOptimum {
  Eigen::VectorXd u;   ///< maximiser found (d), feasible and outside the avoided balls.
  double value = 0.0;  ///< a(u).
};

/// Maximises the acquisition over the feasible part of the unit cube: scores scrambled Sobol
/// candidates (seeded by seed) plus Gaussian candidates around the columns of local_centres,
/// refines the best num_starts (start_separation apart) with bounded L-BFGS, and pulls a refined
/// point that left the feasible set (or came within min_distance of an avoided point) back along
/// the segment from its start by bisection; under a constraint, a random search with shrinking
/// steps (0.02 to 1e-4) around the best point then slides it along the boundary. No point within
/// avoid_radius[i] of column i of avoid (d x m) is returned. feasible may be empty (no constraint).
/// Throws std::runtime_error if no candidate is feasible.
AcquisitionOptimum MaximizeAcquisition(const GpModel& model, const AcquisitionParams& params,
                                       const UnitFeasibility& feasible,
                                       const Eigen::MatrixXd& local_centres,
                                       const Eigen::MatrixXd& avoid,
                                       const Eigen::VectorXd& avoid_radius,
                                       const AcquisitionOptimizerOptions& options,
                                       std::uint64_t seed);

}  // namespace springbok::design
