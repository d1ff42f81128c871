// The observation, privileged observation and action layouts of the locomotion task: ONE table
// per vector, with every entry's name, offset, size and fixed normalisation, so that the policy
// export (learning/export) writes the same layout into its metadata. Each entry is written as
//   obs[offset + i] = scale * (raw_i - shift)
// with raw in SI units and the frames named in `doc`. The layouts are DESIGN.md section 5's.
//
// Observation (133), in order:                 Privileged (46):
//   command (3)       v_x, v_y (m/s), w_z      foot_friction (4)   per leg LF, RF, LH, RH
//   gravity (3)       unit g direction in B    foot_contact (4)    1 in contact, else 0
//   base_lin_vel (3)  v_WB_B (m/s)             foot_force (12)     contact force in B (N)
//   base_ang_vel (3)  w_WB_B (rad/s)           external_wrench (6) push force, torque in B
//   joint_pos (12)    q - q_stand (rad)        design (7)          qbar x4, a, b, phi0
//   joint_vel (12)    qd (rad/s)               link_mass (13)      m_b / m_b nominal - 1
//   joint_pos_err (12) q* - q (rad)
//   ftg_frequency (4) f_i (Hz)                 Action (16):
//   ftg_phase (8)     sin phi_i x4, cos x4       ftg_frequency_offset (4) df_i (x scale)
//   joint_pos_err_hist (24) at t-d1, t-d2      joint_delta (12) dq_j added to the IK target
//   joint_vel_hist (24)     at t-d1, t-d2
//   joint_target_hist (24)  q*_t, q*_{t-1} - q_stand (rad)
//   ftg_base_frequency (1)  f0 (Hz)
//
// With `observation.height_scan` (config.h) the privileged observation has a seventh block,
// height_scan (135) at offset 46, so P = 181: the terrain around the robot on a 15 x 9 grid in the
// base's heading frame (kHeightScanEntry below). The paper's teacher observes "terrain shape" as
// privileged information (Sec. II-C); without it a blind teacher cannot tell a stone from a pit.
#pragma once

#include <array>

#include "engine/data.h"
#include "engine/model.h"
#include "robots/cam_knee.h"
#include "terrains/heightfield.h"

namespace springbok::env {

/// One block of a layout.
struct LayoutEntry {
  const char* name;
  int offset;
  int size;
  float scale;  ///< obs = scale * (raw - shift)
  float shift;
  const char* doc;
};

inline constexpr int kObsDim = 133;
inline constexpr int kPrivilegedDim = 46;
inline constexpr int kActionDim = 16;

// clang-format off
inline constexpr std::array<LayoutEntry, 13> kObservationLayout = {{
    {"command",            0,   3, 1.0f,  0.0f, "v_x, v_y (m/s, in B), yaw rate (rad/s)"},
    {"gravity",            3,   3, 1.0f,  0.0f, "unit gravity direction in B, R_WB^T (0,0,-1)"},
    {"base_lin_vel",       6,   3, 1.0f,  0.0f, "v_WB_B (m/s)"},
    {"base_ang_vel",       9,   3, 0.25f, 0.0f, "w_WB_B (rad/s)"},
    {"joint_pos",          12, 12, 1.0f,  0.0f, "q - q_stand (rad), joint order of the model"},
    {"joint_vel",          24, 12, 0.05f, 0.0f, "qd (rad/s)"},
    {"joint_pos_err",      36, 12, 1.0f,  0.0f, "q* - q (rad), the PD target error now"},
    {"ftg_frequency",      48,  4, 1.0f,  0.0f, "f_i = f0 + df_i (Hz), per leg"},
    {"ftg_phase",          52,  8, 1.0f,  0.0f, "sin(phi_i) for 4 legs, then cos(phi_i)"},
    {"joint_pos_err_hist", 60, 24, 1.0f,  0.0f, "q* - q (rad) at t - delay_1, then t - delay_2"},
    {"joint_vel_hist",     84, 24, 0.05f, 0.0f, "qd (rad/s) at t - delay_1, then t - delay_2"},
    {"joint_target_hist",  108, 24, 1.0f, 0.0f, "last two targets: q*_t, q*_{t-1}, minus q_stand (rad)"},
    {"ftg_base_frequency", 132, 1, 1.0f,  0.0f, "f0 (Hz)"},
}};

inline constexpr std::array<LayoutEntry, 6> kPrivilegedLayout = {{
    {"foot_friction",   0,  4, 1.0f,   1.0f, "Coulomb coefficient per foot"},
    {"foot_contact",    4,  4, 1.0f,   0.0f, "1 if the foot pushes on the ground, else 0"},
    {"foot_force",      8, 12, 0.01f,  0.0f, "contact force on each foot in B (N), xyz per leg"},
    {"external_wrench", 20, 6, 0.02f,  0.0f, "push force (N), then torque (N m), in B"},
    {"design",          26, 7, 1.0f,   0.0f, "qbar per leg (rad), a (m), b (m), phi0 (rad)"},
    {"link_mass",       33, 13, 10.0f, 1.0f, "m_b / m_b nominal per body (payload included)"},
}};

inline constexpr std::array<LayoutEntry, 2> kActionLayout = {{
    {"ftg_frequency_offset", 0, 4, 1.0f, 0.0f, "df_i = frequency_scale * a_i (Hz)"},
    {"joint_delta",          4, 12, 1.0f, 0.0f, "dq_j = joint_scale * a_j (rad) added to IK"},
}};
// clang-format on

// The height scan: points p_ij = p_B + R_z(yaw_B) (x_i, y_j), x_i = kHeightScanX0 + i s for
// i < kHeightScanNx (-0.5 .. 0.9 m, biased forward), y_j = kHeightScanY0 + j s for j <
// kHeightScanNy
// (-0.4 .. 0.4 m), s = kHeightScanSpacing; stored x-major (index i * kHeightScanNy + j). Each raw
// value is z_B - h(p_ij), the depth of the ground below the base, clamped to
// [kHeightScanMin, kHeightScanMax] (a 1 m pit reads as the maximum).
inline constexpr int kHeightScanNx = 15;
inline constexpr int kHeightScanNy = 9;
inline constexpr double kHeightScanX0 = -0.5;      // m
inline constexpr double kHeightScanY0 = -0.4;      // m
inline constexpr double kHeightScanSpacing = 0.1;  // m
inline constexpr double kHeightScanMin = -0.5;     // m
inline constexpr double kHeightScanMax = 1.5;      // m
inline constexpr int kHeightScanDim = kHeightScanNx * kHeightScanNy;
inline constexpr LayoutEntry kHeightScanEntry = {
    "height_scan",  kPrivilegedDim,
    kHeightScanDim, 1.0f,
    0.5f,           "z_B - h at 15 x 9 points in the heading frame, clamped to [-0.5, 1.5] (m)"};

/// Size of the privileged observation with or without the height scan (46 or 181).
constexpr int PrivilegedDim(bool height_scan) {
  return kPrivilegedDim + (height_scan ? kHeightScanDim : 0);
}

/// The entry of `layout` with that name; throws std::out_of_range if there is none.
template <std::size_t N>
const LayoutEntry& FindEntry(const std::array<LayoutEntry, N>& layout, const char* name);

/// Environment-side inputs of the observation (not in engine::Data).
struct ObservationInputs {
  engine::Vec3 command = engine::Vec3::Zero();           ///< v_x, v_y (m/s), yaw rate (rad/s).
  std::array<double, engine::kNumLegs> ftg_phase{};      ///< phi_i (rad).
  std::array<double, engine::kNumLegs> ftg_frequency{};  ///< f_i (Hz).
  double ftg_base_frequency = 0.0;                       ///< f0 (Hz).
  std::array<engine::VecJ, 2> joint_pos_err_hist;        ///< at t - delay_1, t - delay_2.
  std::array<engine::VecJ, 2> joint_vel_hist;            ///< at t - delay_1, t - delay_2.
  std::array<engine::VecJ, 2> joint_target_hist;         ///< q*_t (in force), q*_{t-1} (rad).
};

/// Writes the 133-D observation of (model, data, inputs) into obs[0..133).
void WriteObservation(const engine::Model& model, const engine::Data& data,
                      const ObservationInputs& inputs, float* obs);

/// Writes the 46-D privileged observation into out[0..46): `model` is the environment's
/// (mass-randomised) model, `nominal` the unrandomised one, `designs` the knee designs per leg.
void WritePrivileged(const engine::Model& model, const engine::Model& nominal,
                     const engine::Data& data, const std::array<robots::CamDesign, 4>& designs,
                     float* out);

/// Writes the height-scan block of the privileged row `out` (out[46..181)) for the base pose in
/// `data` over `terrain`.
void WriteHeightScan(const terrains::Heightfield& terrain, const engine::Data& data, float* out);

// ---- implementation of the template ------------------------------------------------------------
const LayoutEntry& FindEntryImpl(const LayoutEntry* entries, std::size_t n, const char* name);
template <std::size_t N>
const LayoutEntry& FindEntry(const std::array<LayoutEntry, N>& layout, const char* name) {
  return FindEntryImpl(layout.data(), N, name);
}

}  // namespace springbok::env
