// engine::Data: the state of one simulated robot and every buffer a step touches. One per
// environment; all storage is fixed-size and inline, so a Data never allocates after it is
// constructed and can be copied to snapshot a state.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>

#include "engine/contact.h"
#include "engine/joint_spring.h"
#include "engine/model.h"
#include "engine/spatial.h"

namespace springbok::engine {

/// Factorisation of an arrow-structured matrix H = M + diag(0_6, d) (the mass matrix plus an
/// optional joint diagonal). H = [[A, B], [B^T, D]] with A the 6x6 base block, B = [B_0 .. B_3]
/// the 6x3 base-leg blocks and D = blockdiag(D_0 .. D_3) the legs' 3x3 blocks (legs do not
/// couple). Solved by block elimination: x_b = S^-1 (r_b - sum_l B_l D_l^-1 r_l) with the Schur
/// complement S = A - sum_l B_l D_l^-1 B_l^T, then x_l = D_l^-1 (r_l - B_l^T x_b).
struct ArrowFactor {
  std::array<Mat3, kNumLegs> D_inv;                           // D_l^-1
  std::array<Eigen::Matrix<double, 6, 3>, kNumLegs> B_D_inv;  // B_l D_l^-1
  Mat6 schur_L;         // the Cholesky factor of S = L L^T, in its lower triangle (Cholesky6)
  Vec6 schur_inv_diag;  // 1 / L_ii (for forward substitutions)
};

/// Aligned to a cache line: with -march=native, Eigen's vectorised kernels on fixed-size members
/// take different (equally valid) rounding paths depending on an object's address modulo 64, so
/// two Data at different offsets could drift apart in the last bits (~4e-18 after 160 rough-terrain
/// steps, found by the environment's determinism test). Fixing the alignment makes results
/// depend on the inputs only.
struct alignas(64) Data {
  explicit Data(const Model& model);

  // ---- state -------------------------------------------------------------------------------
  VecQ q;             // generalised position (kNq x 1), see engine/spatial.h
  VecV v;             // generalised velocity (kNv x 1)
  double time = 0.0;  // simulated time (s)

  // ---- inputs (held over a step) -----------------------------------------------------------
  VecJ q_target;                               // PD position targets (rad)
  VecJ qd_target;                              // PD velocity targets (rad/s), usually 0
  VecJ tau_feedforward;                        // added to the PD torque before clamping (N m)
  Vec3 external_force_W = Vec3::Zero();        // applied at the base origin, in W (N): pushes
  Vec3 external_torque_W = Vec3::Zero();       // applied to the base, in W (N m)
  std::array<double, kNumLegs> foot_friction;  // Coulomb coefficient of each foot on the terrain
  double body_friction = 0.0;                  // ... of the other shapes
  /// Parallel spring of each knee, over its flexion (Model::knee_flexion_sign); the rigid
  /// baseline (no spring) by default. Set per instance, e.g. by robots::SetCamDesign().
  std::array<JointSpringTable, kNumLegs> knee_spring;

  // ---- kinematics (ForwardKinematics) ------------------------------------------------------
  std::array<Transform, kNumBodies> X_PB;  // pose of each body in its parent (X_WB for body 0)
  std::array<Transform, kNumBodies> X_WB;  // pose of each body in the world
  std::array<Motion, kNumBodies> v_body;   // velocity of each body, in its own frame
  std::array<Vec3, kNumLegs> p_WF;         // foot sphere centres in W (m)

  // ---- foot Jacobians (FootJacobians): v_WF = J_base v[0:6] + J_leg v[6+3l : 9+3l] ---------
  std::array<Eigen::Matrix<double, 3, 6>, kNumLegs> J_foot_base;  // W-expressed
  std::array<Mat3, kNumLegs> J_foot_leg;                          // W-expressed

  // ---- dynamics ----------------------------------------------------------------------------
  MatV M;              // joint-space mass matrix (kNv x kNv), both triangles (MassMatrix;
                       // its leg-leg blocks stay the constructor's zeros)
  VecV bias;           // C(q, v) v + g(q): RNEA with zero acceleration (BiasForces)
  VecV tau;            // generalised force applied in the last step (actuation + passive)
  VecV vdot;           // generalised acceleration of the last step
  VecJ tau_motor;      // motor torque of the last step (N m), excluding springs
  VecJ tau_passive;    // passive joint torque of the last step (damping + springs) (N m)
  VecJ tau_spring;     // of which the knee springs (N m; zero on HAA and HFE)
  ArrowFactor factor;  // of M + diag(0, implicit PD terms) (FactorMassMatrix)

  // ---- contacts (the step with a terrain) --------------------------------------------------
  ContactSet contacts;  // found by collision detection
  // Whether the last step detected its contacts a second time, for a foot or shape that the
  // step's impulses sped up beyond its detection margin (engine/step.cc, OutrunsDetection), with
  // that check's model bounds and the body velocities after the step it computed.
  bool redetected = false;
  ReachBounds reach;
  std::array<Motion, kNumBodies> v_body_next;
  ContactSolverWorkspace solver;                      // constraint blocks, warm start
  std::array<Vec3, kMaxContacts> contact_force_W;     // per contact, in W (N)
  std::array<Vec3, kNumLegs> foot_force_W;            // total on each foot, in W (N)
  std::array<bool, kNumLegs> foot_contact;            // foot pushed on the ground this step
  std::array<Vec3, kNumBodies> body_contact_force_W;  // total contact force per body, W (N)
  VecJ joint_limit_torque;                            // torque of the joint-limit constraints

  // ---- workspaces of the recursive algorithms ----------------------------------------------
  std::array<Motion, kNumBodies> a_body;  // spatial accelerations (RNEA, ABA)
  std::array<Force, kNumBodies> f_body;   // spatial forces (RNEA), articulated bias (ABA)
  // (CRBA and ABA keep their leg-lane workspaces on the stack, engine/leg_lanes.h.)
};

}  // namespace springbok::engine
