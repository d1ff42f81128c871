// Contacts between the robot and the terrain: what collision detection finds and the contact
// solver resolves. Fixed capacity, so a step never allocates for them.
#pragma once

#include <array>

#include "engine/model.h"
#include "engine/spatial.h"

namespace springbok::engine {

/// Most contacts one foot gets in a step: the nearest points of up to this many terrain features
/// (engine/foot_collision.h).
inline constexpr int kMaxFootContacts = 3;

/// Most contacts one robot can have in a step (4 feet with up to kMaxFootContacts each, plus
/// bodies touching the ground, up to 4 per shape). Contacts beyond it are dropped, deepest kept,
/// and counted in ContactSet::dropped.
inline constexpr int kMaxContacts = 32;

/// Most cones one leg group solves together: a foot's primary contact and up to this many minus
/// one contacts of the same leg's thigh and shank shapes (ConstraintBlock).
inline constexpr int kMaxLegGroupCones = 3;

/// Rows of a leg group: 3 per cone and the foot's secondaries' normal rows.
inline constexpr int kMaxLegGroupRows = 3 * kMaxLegGroupCones + kMaxFootContacts - 1;

/// One point contact between a robot body and the terrain.
struct Contact {
  int body = 0;              // body index of the robot point (the shank for a foot)
  int leg = -1;              // leg of a foot-sphere contact; -1 for a body-shape contact
  int shape = -1;            // index into Model::collision_shapes; -1 for a foot sphere
  Vec3 p_W = Vec3::Zero();   // contact point on the robot's surface (its deepest point), in W
  Vec3 n_W = Vec3::UnitZ();  // unit normal from the terrain into the robot, in W
  double depth = 0.0;        // penetration depth along n_W (m); > 0 overlapping, <= 0 a gap
                             // within the detection margin
};

/// The contacts of one robot in one step.
struct ContactSet {
  std::array<Contact, kMaxContacts> contacts;
  int count = 0;
  int dropped = 0;  // contacts that did not fit (the shallowest are dropped)

  void Clear() {
    count = 0;
    dropped = 0;
  }
  /// Adds c; when full, replaces the shallowest stored contact if c is deeper.
  void Add(const Contact& c);
};

/// One block of the contact solver: a contact (3 rows: normal, tangent 1, tangent 2, in that
/// order), a foot's secondary contact (its normal row only) or a joint limit (1 row). Its rows are
/// J = [Jb (base columns), Jl (the leg's three joint columns)], so that with the arrow
/// factorisation of H = M + diag (engine/data.h)
///   J_i H^-1 J_j^T = W_i^T W_j + [leg_i == leg_j] K_i Jl_j^T,
///   W_i = L^-1 (Jb_i - Jl_i E_l)^T, K_i = Jl_i D_l^-1, E_l = D_l^-1 B_l^T, S = L L^T.
///
/// A foot touching several terrain features (a stair corner, a valley of rough ground) has one
/// primary contact, its nearest point, with the Coulomb cone, and up to kMaxFootContacts - 1
/// secondary contacts that only keep the foot out of the other features (normal row, no
/// friction). They act on nearly the same point, so Gauss-Seidel between them converges slowly or
/// cycles; the solver instead solves each foot's group exactly as one block (the secondaries'
/// active set by enumeration, the cone by the primary's own solve on the Schur complement).
///
/// A leg whose thigh or shank shape touches the terrain while its foot does (a shank on a stair
/// edge, its foot on the tread below) has the same trouble, worse: the foot and a shank contact
/// are two points of one rigid body, so their 6 rows have rank 5 (the push along the line between
/// the points moves nothing) and with different targets both cannot stick; Gauss-Seidel then
/// raises that internal push sweep after sweep until a cone gives way, and cycles. Such a leg is
/// one leg group (LegGroup): the foot's block, its secondaries and up to kMaxLegGroupCones - 1
/// body contacts of the leg, solved exactly together by enumerating the cones' modes. The full
/// search over the modes costs many contact solves, so a step forms its leg groups only when
/// plain sweeps are slow: after kLegGroupEarlySweeps, if still far from converged, trying only
/// the last sweep's mode (about the cost of the contacts' own solves); from
/// kLegGroupTrendSweeps on with the full search, when the residual's trend would miss the
/// tolerance by kLegGroupSweeps, and at kLegGroupSweeps in any case (engine/contact_solver.cc).
/// Nearly every step converges in a few sweeps without them.
struct ConstraintBlock {
  int rows = 3;         // 3 for a contact, 1 for a secondary contact or a joint limit
  int leg = -1;         // leg whose joints the rows touch; -1 if they touch only the base
  int contact = -1;     // index into the ContactSet, -1 for a joint limit
  int joint = -1;       // the limited joint, -1 for a contact
  double mu = 0.0;      // friction coefficient (contacts)
  double target = 0.0;  // lower bound of the normal (or joint-limit) velocity (m/s or rad/s)
  Mat3 frame = Mat3::Identity();  // rows: n, t1, t2 in W (contacts)
  Eigen::Matrix<double, 3, 6> Jb = Eigen::Matrix<double, 3, 6>::Zero();
  Mat3 Jl = Mat3::Zero();
  Eigen::Matrix<double, 6, 3> W = Eigen::Matrix<double, 6, 3>::Zero();
  Mat3 K = Mat3::Zero();
  Mat3 G = Mat3::Identity();      // diagonal Delassus block J_i H^-1 J_i^T
  Mat3 G_inv = Mat3::Identity();  // its inverse (contacts), for the sticking solve
  Eigen::Vector2d slip_direction = Eigen::Vector2d::UnitX();  // unit slip in (t1, t2), last slide
  bool sliding = false;        // slid in the last sweep (slip_direction is a warm start)
  Vec3 c_free = Vec3::Zero();  // constraint-space velocity without any impulse
  Vec3 lambda = Vec3::Zero();  // impulse (N s or N m s)
  // Foot groups (see above). A secondary has primary >= 0 and is solved with it; a primary lists
  // its secondaries and the Delassus terms between the group's rows.
  int primary = -1;
  int num_secondaries = 0;
  std::array<int, kMaxFootContacts - 1> secondaries{};
  Eigen::Matrix<double, 3, kMaxFootContacts - 1> G_ps =
      Eigen::Matrix<double, 3, kMaxFootContacts - 1>::Zero();  // primary rows x secondary normals
  Eigen::Matrix<double, kMaxFootContacts - 1, kMaxFootContacts - 1> G_ss =
      Eigen::Matrix<double, kMaxFootContacts - 1, kMaxFootContacts - 1>::Identity();
  unsigned active_secondaries = 0;  // bit a: secondary a pushed in the last sweep
  // Leg groups (see above). A body contact with group_primary >= 0 is solved with that foot
  // primary, whose group_bodies list them.
  int group_primary = -1;
  int num_group_bodies = 0;
  std::array<int, kMaxLegGroupCones - 1> group_bodies{};
};

/// The Delassus matrix of one leg group's rows: cone c (0 the foot's primary, then its
/// group_bodies in order) in rows 3c .. 3c+2 (n, t1, t2), then the foot's secondaries' normal
/// rows. The modes of the last sweep are kept as the next sweep's first guess.
struct LegGroup {
  int cones = 0;  // 1 + num_group_bodies of the primary; 0 for a leg without a group
  int rows = 0;   // 3 * cones + num_secondaries
  Eigen::Matrix<double, kMaxLegGroupRows, kMaxLegGroupRows> G =
      Eigen::Matrix<double, kMaxLegGroupRows, kMaxLegGroupRows>::Identity();
  unsigned mode = 0;  // last sweep's modes (ConeMode digits, engine/contact_solver.cc)
  bool exact = true;  // false once no mode was consistent in this step: contact by contact then
};

inline constexpr int kMaxConstraints = kMaxContacts + kNumJoints;

/// Buffers of the contact solver, one per robot (inside Data).
struct ContactSolverWorkspace {
  std::array<ConstraintBlock, kMaxConstraints> blocks;
  int num_blocks = 0;
  Vec6 w = Vec6::Zero();         // sum_i W_i lambda_i
  std::array<Vec3, kNumLegs> y;  // sum_{i in leg l} Jl_i^T lambda_i
  std::array<LegGroup, kNumLegs> leg_groups;
  // Warm start: last step's contacts and their impulses in W.
  std::array<Contact, kMaxContacts> previous;
  std::array<Vec3, kMaxContacts> previous_impulse_W;
  int num_previous = 0;
  int iterations = 0;      // Gauss-Seidel sweeps used in the last step
  double residual = 0.0;   // largest impulse change in the last sweep (N s)
  int extrapolations = 0;  // geometric extrapolations taken in the last solve
  bool fell_back = false;  // a solve of the last step extrapolated, missed the tolerance and
                           // was done again without extrapolating (engine/step.cc)
};

inline void ContactSet::Add(const Contact& c) {
  if (count < kMaxContacts) {
    contacts[count++] = c;
    return;
  }
  ++dropped;
  int shallowest = 0;
  for (int i = 1; i < count; ++i) {
    if (contacts[i].depth < contacts[shallowest].depth) shallowest = i;
  }
  if (c.depth > contacts[shallowest].depth) contacts[shallowest] = c;
}

}  // namespace springbok::engine
