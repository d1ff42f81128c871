// The batched, design-conditioned locomotion environment (DESIGN.md section 5; paper Sec. II-C):
// N quadrupeds, each with its own Model copy (link masses randomised in place) and Data, stepped
// in parallel with TBB, behind the ppo::VecEnv interface.
//
// One policy step of environment i (50 Hz by default):
//   1. actions a (16) clipped; FTG frequencies f_l = clamp(f0 + s_f a_l, 0, f_max) (Hz); phases
//      advanced by 2 pi f_l dt_policy (learning/env/ftg.h);
//   2. foot targets p_BF_l = stand foot + (0, 0, F(phi_l)) in B, joint targets by analytic IK
//      (learning/env/leg_ik.h) plus s_q a_{4+j}; the PD actuator tracks them;
//   3. pushes and command changes scheduled from the environment's stream take effect;
//   4. `substeps` engine steps of physics_dt, the episode metrics accumulated per engine step;
//   5. reward (learning/env/rewards.h), termination (base or thigh contact, tilt), time-out;
//      divergence (non-finite state, runaway velocity) resets the environment and is counted;
//   6. ended environments move on the curriculum and reset; observations are written.
//
// Randomness: environment i's episode e draws its k-th number from
// terrains::HashKeys(seed, i, e, k) (SplitMix64, counter based), so results do not depend on the
// thread count or the order of the environments, and an auto-reset is exactly an explicit
// ResetEnvironment(i, e + 1). No heap allocation in Step() after the first call with an output
// (measured by the tests with tests/support/alloc_counter.h).
#pragma once

#include <tbb/task_arena.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/data.h"
#include "engine/model.h"
#include "learning/env/config.h"
#include "learning/env/leg_ik.h"
#include "learning/env/observation.h"
#include "learning/env/rewards.h"
#include "learning/ppo/vec_env.h"
#include "robots/cam_knee.h"
#include "terrains/curriculum.h"

namespace springbok::env {

/// Per-episode metrics, the order of VecEnvSpec::metric_names.
inline constexpr std::array<const char*, 22> kMetricNames = {
    "cotr",            ///< sum tau_motor^2 dt / (m g distance)
    "tracking_error",  ///< mean |c_xy - v_xy| (m/s)
    "peak_torque",     ///< max |tau_motor| (N m)
    "distance",        ///< horizontal path length (m)
    "fell",            ///< 1 if it ended by contact or tilt
    "time_out",        ///< 1 if it ended by the time limit
    "diverged",        ///< 1 if it was reset because the simulation diverged
    "length_s",        ///< episode duration (s)
    "return",          ///< undiscounted sum of rewards
    // max |tau_motor_j| per joint (N m), in the engine's joint order (legs LF, RF, LH, RH)
    // clang-format off
    "peak_torque_LF_HAA", "peak_torque_LF_HFE", "peak_torque_LF_KFE",
    "peak_torque_RF_HAA", "peak_torque_RF_HFE", "peak_torque_RF_KFE",
    "peak_torque_LH_HAA", "peak_torque_LH_HFE", "peak_torque_LH_KFE",
    "peak_torque_RH_HAA", "peak_torque_RH_HFE", "peak_torque_RH_KFE",
    // clang-format on
    "terrain_row",  ///< curriculum row (difficulty level) of the episode's tile, 0 = easiest
};
/// Index of the first per-joint peak torque in kMetricNames.
inline constexpr int kPeakTorqueJointMetric = 9;
/// Index of terrain_row in kMetricNames.
inline constexpr int kTerrainRowMetric = 21;
inline constexpr int kNumMetrics = static_cast<int>(kMetricNames.size());

/// History ring length (physics steps): the largest history delay is kMaxHistory - 1 steps.
inline constexpr int kMaxHistory = 17;

/// Everything of one environment besides its Model and Data. Plain data, saved by SaveState().
struct EnvState {
  std::uint64_t episode = 0;  ///< per-environment episode counter (keys the stream).
  std::uint64_t draw = 0;     ///< next draw of this episode's stream.
  terrains::Tile tile;
  engine::Vec3 spawn = engine::Vec3::Zero();            ///< tile centre (x, y, terrain height) (m).
  std::array<robots::CamDesign, 4> designs;             ///< knee design per leg.
  std::array<double, engine::kNumBodies> mass_scale{};  ///< inertia scale per body.
  engine::Vec3 command = engine::Vec3::Zero();
  double next_command_time = 0.0;  ///< s since the episode start.
  double next_push_time = 0.0;
  double push_end_time = -1.0;
  engine::Vec3 push_force_W = engine::Vec3::Zero();
  engine::Vec3 push_torque_W = engine::Vec3::Zero();
  std::array<double, engine::kNumLegs> phase{};        ///< FTG phases (rad).
  std::array<double, engine::kNumLegs> frequency{};    ///< FTG frequencies (Hz).
  engine::VecJ target_prev1 = engine::VecJ::Zero();    ///< q*_{t-1} (rad).
  engine::VecJ target_prev2 = engine::VecJ::Zero();    ///< q*_{t-2} (rad).
  std::array<engine::VecJ, kMaxHistory> pos_err_ring;  ///< q* - q per physics step.
  std::array<engine::VecJ, kMaxHistory> vel_ring;      ///< qd per physics step.
  int ring_head = 0;                                   ///< slot of the newest entry.
  int step = 0;                                        ///< policy steps in this episode.
  double commanded_distance = 0.0;                     ///< sum |c_xy| dt_policy (m).
  double off_platform_distance = 0.0;  ///< path length outside the spawn platform (m).
  EpisodeAccumulator metrics;
};

class LocomotionEnv final : public ppo::VecEnv {
 public:
  /// Builds the curriculum terrain and num_envs copies of `model` (default: config.robot,
  /// robots::AnymalC() or the URDF it names; robots::UrdfImportError if that fails).
  /// Validates `config` (ConfigError). Call Reset() before Step().
  explicit LocomotionEnv(const EnvConfig& config);
  LocomotionEnv(const EnvConfig& config, const engine::Model& model);
  ~LocomotionEnv() override;

  const ppo::VecEnvSpec& spec() const override { return spec_; }
  void Reset(std::uint64_t seed, ppo::VecEnvOutput* out) override;
  /// actions: (num_envs x 16). Throws std::invalid_argument for another shape.
  void Step(const nn::Matrix& actions, ppo::VecEnvOutput* out) override;
  /// Appends the seed, every environment's engine state (pose, velocity, inputs, contact warm
  /// start) and EnvState as this build's in-memory bytes: resume with the same binary. Models
  /// and knee tables are rebuilt from the saved mass scales and designs on load.
  void SaveState(std::string* bytes) const override;
  void LoadState(const std::string& bytes) override;

  /// Starts episode `episode` of environment `env` on its current tile from the stream
  /// (seed, env, episode): the same function the auto-reset calls.
  void ResetEnvironment(int env, std::uint64_t episode);
  /// Writes the current observation and privileged rows of every environment.
  void WriteObservations(nn::Matrix* obs, nn::Matrix* privileged) const;

  const EnvConfig& config() const { return config_; }
  const terrains::Curriculum& curriculum() const { return curriculum_; }
  const engine::Model& nominal_model() const { return nominal_; }
  const engine::Model& model(int env) const { return slots_[env].model; }
  const engine::Data& data(int env) const { return slots_[env].data; }
  const EnvState& state(int env) const { return slots_[env].state; }
  /// Environments reset because their simulation diverged, since Reset().
  std::int64_t divergence_count() const;

 private:
  // Aligned to 64 bytes so that every environment's Data sits at the same address modulo the
  // widest SIMD packet (AVX-512): the engine's results depend on that alignment in the last bits
  // (two Data 32 bytes apart diverge by 4e-18 m after 161 rough-terrain steps), which would make
  // two env instances, or a resumed run, differ.
  struct alignas(64) Slot {
    explicit Slot(const engine::Model& m) : model(m), data(model) {}
    engine::Model model;
    engine::Data data;
    EnvState state;
    bool ended = false;  // set by the last Step()
    std::array<double, kNumMetrics> ended_metrics{};
    std::int64_t divergences = 0;
  };

  void StepEnv(int env, const float* action, float* obs, float* privileged, float* reward,
               std::uint8_t* done, std::uint8_t* time_out);
  void FinishEpisode(int env, bool fell, bool time_out, bool diverged);
  void ApplyMasses(Slot* slot) const;
  void WriteRows(int env, float* obs, float* privileged) const;
  template <typename Body>
  void ParallelForEnvs(const Body& body);

  EnvConfig config_;
  engine::Model nominal_;
  LegGeometry geometry_;
  std::array<engine::Vec3, engine::kNumLegs> stand_foot_B_;  // nominal foot targets in B (m)
  terrains::Curriculum curriculum_;
  ppo::VecEnvSpec spec_;
  int history_1_ = 2;  // delays in physics steps
  int history_2_ = 4;
  int episode_steps_ = 0;
  std::uint64_t seed_ = 0;
  bool was_reset_ = false;
  std::vector<Slot> slots_;
  std::vector<ppo::EpisodeInfo> info_pool_;  // recycled EpisodeInfo buffers
  mutable tbb::task_arena arena_;
};

}  // namespace springbok::env
