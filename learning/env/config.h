// Configuration of the locomotion task (learning/env): every weight, range and rate of the
// environment, with its default, the paper's five task presets by name, and YAML overrides.
//
// Defaults follow DESIGN.md section 5 and the paper (Bjelonic et al., RA-L 2023, Sec. II-C and
// III-A): policy at 50 Hz over 4 physics steps of 5 ms, friction in [0.5, 2], pushes up to 50 N
// and 50 N m, link masses +-10 %, commands x in [-1.2, 1.2] m/s, y in [-0.6, 0.6] m/s, yaw in
// [-1.2, 1.2] rad/s. Numbers the paper leaves open (reward weights, FTG gains, push timing) are
// ours and documented next to each field.
//
// YAML (yaml-cpp): a mapping whose optional key `task` picks a preset first; every other key is a
// dotted path of the fields below, nested or flat (`rewards: {torque: -1e-5}` or
// `rewards.torque: -1e-5`). Ranges are two-element sequences [lo, hi]. Unknown keys, values of
// the wrong type and values that fail ValidateEnvConfig() throw ConfigError naming the file, key
// and value. ConfigFieldTable() lists every key with its default and meaning.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "robots/cam_knee.h"
#include "terrains/curriculum.h"

namespace springbok::env {

/// A bad configuration: the message names the file (if any), key and value.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Closed interval [lo, hi].
struct Range {
  double lo = 0.0;
  double hi = 0.0;
};

/// Foot Trajectory Generator (learning/env/ftg.h).
struct FtgConfig {
  double base_frequency = 1.25;  ///< f0 (Hz): the phase advances by 2 pi (f0 + df_i) dt.
  double clearance = 0.20;       ///< swing apex height h above the nominal foot (m).
  double max_frequency = 4.0;    ///< |f0 + df_i| is clamped to [0, max_frequency] (Hz).
  double stance_height = 0.0;    ///< nominal foot height offset in B added to the stand (m).
};

/// Scaling of the 16-D action a = [df (4), dq (12)] (learning/env/observation.h).
struct ActionConfig {
  double frequency_scale = 1.0;  ///< df_i = frequency_scale * a_i (Hz).
  double joint_scale = 0.25;     ///< dq_j = joint_scale * a_{4+j} (rad), added to the IK target.
  double clip = 10.0;            ///< actions are clipped to [-clip, clip] first.
};

/// Reward weights (paper Sec. II-C3). r_t = dt_policy * sum_i w_i term_i (learning/env/rewards.h).
struct RewardConfig {
  double tracking_lin_vel = 1.0;       ///< w of exp(-|v_cmd_xy - v_B_xy|^2 / sigma_lin).
  double tracking_yaw_rate = 0.5;      ///< w of exp(-(w_cmd - w_B_z)^2 / sigma_yaw).
  double sigma_lin = 0.25;             ///< (m/s)^2.
  double sigma_yaw = 0.25;             ///< (rad/s)^2.
  double lin_vel_z = -2.0;             ///< w of v_B_z^2.
  double ang_vel_xy = -0.05;           ///< w of w_B_x^2 + w_B_y^2.
  double target_acceleration = -0.01;  ///< w of |q*_t - 2 q*_{t-1} + q*_{t-2}|^2.
  double torque = -1e-5;               ///< w of sum_j tau_motor_j^2 (mean over the substeps).
  double joint_speed_limit = -1.0;     ///< w of sum_j max(|qd_j| - soft * qd_max_j, 0).
  double soft_speed_limit = 0.9;       ///< soft: fraction of the velocity limit that is free.
  double foot_slip = -0.1;             ///< w of sum_l contact_l |v_foot_l_xy|^2.
  /// Clip each step's reward at 0 from below (legged_gym's only_positive_rewards): with negative
  /// steps, ending the episode early pays, and PPO learns to fall.
  bool only_positive = true;
};

/// Termination.
struct TerminationConfig {
  double episode_length_s = 20.0;  ///< time-out (s), flagged separately.
  double max_tilt = 1.0;           ///< angle between base z and world z that ends it (rad).
  bool base_contact = true;        ///< end on base-terrain contact.
  bool thigh_contact = true;       ///< end on thigh-terrain contact.
  double max_base_speed = 50.0;    ///< divergence: |v_B| or |w_B| above this (m/s, rad/s).
  double max_joint_speed = 200.0;  ///< divergence: any |qd_j| above this (rad/s).
};

/// Per-episode randomisation. Ranges with lo = hi are fixed values.
struct RandomizationConfig {
  /// "random": uniform over robots::CamDesignBounds by rejection on the constraints;
  /// "fixed": `fixed_design` every episode.
  std::string design_mode = "random";
  robots::CamDesign fixed_design;    ///< rigid baseline by default.
  double qbar_jitter = 0.0;          ///< per-leg qbar += U(-j, j) (rad), resampled if infeasible.
  Range friction{0.5, 2.0};          ///< per foot Coulomb coefficient.
  double push_force = 50.0;          ///< |f| ~ U[0, push_force] (N), random direction, in W.
  double push_torque = 50.0;         ///< |n| ~ U[0, push_torque] (N m), random direction, in W.
  Range push_interval{4.0, 8.0};     ///< time between pushes (s).
  double push_duration = 0.1;        ///< each push is held this long (s).
  double link_mass = 0.10;           ///< each body's inertia scaled by U[1 - m, 1 + m].
  double payload_mass = 0.0;         ///< extra point mass at the base (kg), the payload task.
  Range command_x{-1.2, 1.2};        ///< m/s, in B.
  Range command_y{-0.6, 0.6};        ///< m/s, in B.
  Range command_yaw{-1.2, 1.2};      ///< rad/s.
  double command_resample_s = 10.0;  ///< commands are redrawn this often within an episode (s).
  /// > 0: the spawn point is offset from the tile centre by U[-s, s] in x and in y (m), at most
  /// half the spawn platform. At 0 every episode of a tile starts from one pose, so a fixed
  /// command meets one layout of its stones or steps: on stepping stones row 9 the shipped rough
  /// teacher reaches 5-79 % depending on the curriculum seed's layout alone.
  double spawn_offset = 0.0;
};

/// Observation history delays (DESIGN.md section 5: t - 0.01 s and t - 0.02 s).
struct HistoryConfig {
  double delay_1 = 0.01;  ///< s, a whole number of physics steps.
  double delay_2 = 0.02;  ///< s, a whole number of physics steps, > delay_1.
};

/// Optional parts of the observation (learning/env/observation.h).
struct ObservationConfig {
  /// Append the terrain height scan (135 values, kHeightScanEntry) to the privileged observation,
  /// P = 46 + 135: the teacher sees the terrain shape, as the paper's does (Sec. II-C). On by
  /// default for the stairs and rough presets; a policy keeps the setting it was trained with.
  bool height_scan = false;
};

struct EnvConfig {
  std::string task = "flat";  ///< preset this config started from.
  /// The robot: "anymal_c" (the built-in ANYmal C) or the path of a URDF file
  /// (robots/urdf_import.h), read when the environment is built.
  std::string robot = "anymal_c";
  int num_envs = 1;               ///< N environments.
  double physics_dt = 0.005;      ///< engine step (s).
  int substeps = 4;               ///< physics steps per policy step (50 Hz by default).
  int threads = 0;                ///< TBB arena size for stepping; 0 = TBB's default.
  double spawn_clearance = 0.02;  ///< base placed this far above the standing height (m).
  FtgConfig ftg;
  ActionConfig action;
  RewardConfig rewards;
  TerminationConfig termination;
  RandomizationConfig randomization;
  HistoryConfig history;
  ObservationConfig observation;
  robots::CamKneeParams cam;  ///< spring and design-space numbers.
  robots::CamDesignBounds design_bounds;
  terrains::CurriculumParams curriculum;  ///< tiles; `curriculum.columns` by preset.

  /// Policy period dt_policy = substeps * physics_dt (s).
  double policy_dt() const { return substeps * physics_dt; }
};

/// Names of the task presets: "standing", "payload", "stairs", "flat", "rough".
const std::vector<std::string>& TaskNames();

/// The preset of a task (paper Sec. III-A):
///   standing  flat ground, zero commands;
///   payload   flat ground, 20 kg on the base;
///   stairs    stairs up and down;
///   flat      flat ground;
///   rough     stepping stones, flat and rough patches (the paper's design task).
/// Throws ConfigError listing the valid names for an unknown task.
EnvConfig TaskConfig(std::string_view task);

/// Upper bounds ValidateEnvConfig enforces: environments per process, TBB threads, the physics
/// step (s; the engine's contact handling is tuned for steps of a few ms) and an episode (s).
inline constexpr int kMaxEnvs = 1 << 16;
inline constexpr int kMaxThreads = 1024;
inline constexpr double kMaxPhysicsDt = 0.05;
inline constexpr double kMaxEpisodeLength = 3600.0;

/// Throws ConfigError naming the key and value of the first invalid field (non-positive rates,
/// ranges with lo > hi or negative where a magnitude is meant, a fixed design outside the design
/// space, ...). `source` (a file name, may be empty) prefixes the message.
void ValidateEnvConfig(const EnvConfig& config, std::string_view source = "");

/// Throws ConfigError (naming `source`, and the key) unless `yaml` is valid YAML of at most one
/// document in which no key is given twice, in one mapping or spelt both dotted and nested (YAML
/// parsers keep only one of them). ParseEnvConfig checks this first.
void CheckConfigYaml(const std::string& yaml, std::string_view source);

/// Applies the YAML text `yaml` to the preset it names (or to `base` if it has no `task` key) and
/// validates the result. `source` names the text in errors.
EnvConfig ParseEnvConfig(const std::string& yaml, std::string_view source,
                         const EnvConfig& base = EnvConfig{});

/// Reads and parses the YAML file at `path` (ParseEnvConfig); errors name the file.
EnvConfig LoadEnvConfig(const std::string& path, const EnvConfig& base = EnvConfig{});

/// One documented configuration key.
struct ConfigFieldInfo {
  std::string key;            ///< dotted path, e.g. "rewards.torque".
  std::string default_value;  ///< in YAML syntax, from a default EnvConfig.
  std::string doc;            ///< meaning and unit.
};

/// Every configuration key with its default and meaning, in declaration order.
std::vector<ConfigFieldInfo> ConfigFieldTable();

/// The config as YAML (every key), for printing and saving with a run.
std::string ToYaml(const EnvConfig& config);

}  // namespace springbok::env
