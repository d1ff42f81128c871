// BayesOpt: sequential (or batched) Bayesian optimisation with an ask/tell interface, for the
// design loop of DESIGN.md section 6. It minimises a black box over a box, under an optional
// known constraint c(x) >= 0:
//
//   BayesOpt bo(options);
//   for (int i = 0; i < budget; ++i) {
//     const Eigen::VectorXd x = bo.Ask()[0];
//     bo.Tell(x, f(x));                 // or Tell(x, mean, standard_error^2) for a noisy estimate
//   }
//   const Recommendation best = bo.Recommend();
//
// The first num_initial designs come from a scrambled Sobol sequence (infeasible points skipped);
// afterwards each Ask fits the GP of gp.h to all observations (warm-started from the previous
// hyperparameters) and maximises log EI (or UCB) with the noisy incumbent. A batch of q > 1
// suggestions is built by the "kriging believer" rule: after each pick the GP is conditioned on a
// fantasy observation equal to its posterior mean there, which removes that point's variance and
// spreads the batch out; on top of that, suggestions of one batch keep batch_separation apart and
// away from the observed points. The whole state (observations, hyperparameters, random generator,
// Sobol position) can be saved and restored exactly, so that a resumed run continues identically.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "design/acquisition.h"
#include "design/gp.h"
#include "design/sobol.h"

namespace springbok::design {

/// A known constraint: x is feasible when c(x) >= 0. Several constraints: return their minimum.
using Constraint = std::function<double(const Eigen::VectorXd& x)>;

struct BayesOptOptions {
  Eigen::VectorXd lower;  ///< box lower bounds (d), finite.
  Eigen::VectorXd upper;  ///< box upper bounds (d), > lower.
  Constraint constraint;  ///< known constraint c(x) >= 0, or empty for none.
  std::uint64_t seed = 0;
  int num_initial = 0;  ///< Sobol designs before the GP is used; 0 means max(5, 2 d).
  AcquisitionKind acquisition = AcquisitionKind::kLogEi;
  double ucb_beta = 2.0;
  /// No suggestion lies within min_distance of an observed design, nor within batch_separation of
  /// another suggestion of the same batch (distances in the box scaled to the unit cube).
  double min_distance = 1e-6;
  double batch_separation = 0.05;
  GpOptions gp;
  AcquisitionOptimizerOptions optimizer;
};

/// One evaluated design.
struct Observation {
  Eigen::VectorXd x;       ///< design (d), in the box.
  double y = 0.0;          ///< objective value (finite).
  double noise_var = 0.0;  ///< known variance of y (0 if exact or unknown).
};

/// The recommended design: the feasible evaluated point of smallest posterior mean.
struct Recommendation {
  Eigen::VectorXd x;  ///< design (d).
  double y = 0.0;     ///< its observed value.
  double mean = 0.0;  ///< its posterior mean, in y units (through the inverse transform).
  int index = -1;     ///< its position in observations().
};

class BayesOpt {
 public:
  /// Validates the options (throws std::invalid_argument naming the bad value).
  explicit BayesOpt(BayesOptOptions options);

  /// q >= 1 designs to evaluate next, each feasible and distinct.
  std::vector<Eigen::VectorXd> Ask(int q = 1);

  /// Records f(x) = y. Throws std::invalid_argument, leaving the state unchanged, if x has the
  /// wrong size or lies outside the box, or y or noise_var is not finite (or noise_var < 0).
  void Tell(const Eigen::VectorXd& x, double y, double noise_var = 0.0);

  /// See Recommendation. Throws std::runtime_error if no feasible design has been evaluated.
  Recommendation Recommend() const;

  /// Writes the state to path atomically (a temporary file renamed over path).
  void Save(const std::string& path) const;

  /// Restores a state written by Save. options must describe the same problem (dimension, box,
  /// seed and number of initial designs are checked) and supply the constraint again.
  static BayesOpt Load(const std::string& path, BayesOptOptions options);

  const std::vector<Observation>& observations() const { return observations_; }
  const BayesOptOptions& options() const { return options_; }
  int dim() const { return static_cast<int>(options_.lower.size()); }
  /// Hyperparameters of the last fit (d + 2), empty before the first.
  const Eigen::VectorXd& theta() const { return theta_; }

 private:
  Eigen::VectorXd ToUnit(const Eigen::VectorXd& x) const;
  Eigen::VectorXd FromUnit(const Eigen::VectorXd& u) const;
  bool Feasible(const Eigen::VectorXd& x) const;
  GpData UnitData() const;

  BayesOptOptions options_;
  ScrambledSobol sobol_;
  std::int64_t sobol_index_ = 0;  // next index of the initial-design Sobol sequence
  std::mt19937_64 rng_;
  Eigen::VectorXd theta_;
  std::vector<Observation> observations_;
};

}  // namespace springbok::design
