// Hard contacts and joint limits as velocity-level constraints, solved block by block in
// Gauss-Seidel sweeps with an exact Coulomb cone per contact (after Hwangbo et al., "Per-Contact
// Iteration Method for Solving Contact Dynamics", RA-L 2018), warm-started from the last step.
#pragma once

#include "engine/contact.h"
#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// Linear velocity Jacobian of the point p_W fixed to body b, in W: v_p = Jb v[0:6] + Jl
/// v[6+3l : 9+3l], l the body's leg (Jl = 0 for the base). Needs ForwardKinematics.
void PointJacobian(const Model& model, const Data& data, int body, const Vec3& p_W,
                   Eigen::Matrix<double, 3, 6>* Jb, Mat3* Jl);

/// Fills data->solver.blocks from data->contacts (one 3-row block each; a foot's second and third
/// contacts, its primary's secondaries, one row: their normal) and from the joints whose free
/// motion v_free would cross a position limit within the step (one 1-row block each), with
/// their Delassus terms from data->factor (the factorisation of the step's H) and warm-start
/// impulses from the previous step's contacts.
void BuildConstraints(const Model& model, const VecV& v_free, Data* data);

/// Gauss-Seidel over the blocks until no impulse changes by more than
/// model.options.contact_tolerance (or contact_iterations sweeps). Each contact gets the exact
/// solution of its own 3x3 problem given the others: no impulse if it separates, else sticking if
/// that stays inside the cone |lambda_t| <= mu lambda_n, else sliding on the cone with the
/// friction opposing the slip. A foot with several contacts is one block: its primary's cone and
/// its secondaries' normal rows solved together exactly (engine/contact.h, ConstraintBlock); so is
/// a foot with the contacts of its own leg's thigh and shank (a leg group), by enumerating the
/// cones' modes (off, sticking, sliding), once the plain sweeps have failed to converge for a
/// while (a foot and its shank on one rigid body can make them cycle; engine/contact.h). Where
/// the sweeps converge slowly at a steady ratio, the impulses jump ahead along that geometric
/// convergence, projected into their cones (model.options.contact_extrapolation), and the sweeps
/// go on from there to the same stopping test. A solve that has extrapolated and then stalls (no
/// new lowest residual for a while) stops early, unconverged: the step then solves again without
/// extrapolation (engine/step.cc). allow_extrapolation = false turns it off for this solve,
/// whatever model.options says. data->solver reports the sweeps, the last residual and the
/// extrapolations taken.
/// Returns the velocity change the impulses make, H^-1 J^T lambda (kNv x 1), with H factored in
/// data->factor.
VecV SolveConstraints(const Model& model, Data* data, bool allow_extrapolation = true);

/// The pseudo-velocity that pushes penetrating contacts out by penetration_recovery of their
/// depth beyond penetration_slop (normal rows only, split from the velocities so that no kinetic
/// energy is added; a foot's normal rows solved together exactly): H^-1 J_n^T lambda_p
/// (kNv x 1) for the pseudo-impulses lambda_p, zero when nothing penetrates.
VecV PositionCorrection(const Model& model, const Data& data);

/// Records this step's contacts and impulses for the next step's warm start, and the contact
/// forces (impulse / dt) per contact, per foot and per body in data.
void StoreContactResults(const Model& model, Data* data);

}  // namespace springbok::engine
