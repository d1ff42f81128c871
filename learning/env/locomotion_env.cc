#include "learning/env/locomotion_env.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "engine/kinematics.h"
#include "engine/step.h"
#include "learning/env/ftg.h"
#include "robots/anymal_c.h"
#include "robots/standing.h"
#include "robots/urdf_import.h"
#include "terrains/random.h"

namespace springbok::env {
namespace {

using engine::kNumJoints;
using engine::kNumLegs;
using engine::Vec3;
using engine::VecJ;

// Point of the payload on the base, in B (m): on top of the trunk.
const Vec3 kPayloadOffset(0.0, 0.0, 0.1);
// Rejection sampling budget of a feasible design (a box draw is feasible ~1 time in a few).
constexpr int kMaxDesignDraws = 10000;
constexpr int kMaxJitterDraws = 100;

// The counter-based stream of one episode: draw k is HashKeys(seed, env, episode, k).
class Stream {
 public:
  Stream(std::uint64_t seed, int env, EnvState* state) : seed_(seed), env_(env), state_(state) {}
  double Unit() {
    return terrains::ToUnitDouble(terrains::HashKeys(seed_, static_cast<std::uint64_t>(env_),
                                                     state_->episode, state_->draw++));
  }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Unit(); }
  double Uniform(const Range& r) { return Uniform(r.lo, r.hi); }
  // Uniform direction on the unit sphere (Marsaglia-free: z uniform, azimuth uniform).
  Vec3 Direction() {
    const double z = Uniform(-1.0, 1.0);
    const double t = Uniform(0.0, 2.0 * std::numbers::pi);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(t), r * std::sin(t), z};
  }

 private:
  std::uint64_t seed_;
  int env_;
  EnvState* state_;
};

terrains::CurriculumParams CheckedCurriculum(const EnvConfig& config) {
  ValidateEnvConfig(config);
  return config.curriculum;
}

bool Finite(const engine::Data& d) { return d.q.allFinite() && d.v.allFinite(); }

// Appends or reads plain bytes: the one field list of the saved state serves both directions.
class ByteWriter {
 public:
  explicit ByteWriter(std::string* out) : out_(out) {}
  template <typename T>
  void operator()(const T& x) {
    out_->append(reinterpret_cast<const char*>(&x), sizeof(T));
  }

 private:
  std::string* out_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::string& in) : in_(in) {}
  template <typename T>
  void operator()(T& x) {
    if (pos_ + sizeof(T) > in_.size()) {
      throw std::runtime_error("LocomotionEnv::LoadState: state is truncated");
    }
    std::memcpy(reinterpret_cast<char*>(&x), in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
  }
  bool done() const { return pos_ == in_.size(); }

 private:
  const std::string& in_;
  std::size_t pos_ = 0;
};

// Every field of an environment that determines its future: the Data inputs, state and contact
// warm start, and the EnvState. (Model inertias and knee tables are rebuilt from the state.)
template <typename Io, typename D, typename S>
void VisitEnv(Io& io, D& d, S& s) {
  io(d.q);
  io(d.v);
  io(d.time);
  io(d.q_target);
  io(d.qd_target);
  io(d.tau_feedforward);
  io(d.external_force_W);
  io(d.external_torque_W);
  io(d.foot_friction);
  io(d.body_friction);
  io(d.tau_motor);
  io(d.foot_contact);
  io(d.foot_force_W);
  io(d.body_contact_force_W);
  io(d.solver.previous);
  io(d.solver.previous_impulse_W);
  io(d.solver.num_previous);
  io(s);
}

constexpr char kMagic[8] = {'S', 'P', 'B', 'K', 'E', 'N', 'V', '1'};

}  // namespace

namespace {

engine::Model ConfiguredRobot(const EnvConfig& config) {
  return config.robot == "anymal_c" ? robots::AnymalC() : robots::ImportUrdf(config.robot);
}

}  // namespace

LocomotionEnv::LocomotionEnv(const EnvConfig& config)
    : LocomotionEnv(config, ConfiguredRobot(config)) {}

LocomotionEnv::LocomotionEnv(const EnvConfig& config, const engine::Model& model)
    : config_(config),
      nominal_(model),
      geometry_(MakeLegGeometry(model)),
      curriculum_(CheckedCurriculum(config)),
      arena_(config.threads > 0 ? config.threads : tbb::task_arena::automatic) {
  static_assert(alignof(Slot) >= 64, "Slot pins the alignment of Data (see its comment)");
  nominal_.options.dt = config_.physics_dt;
  for (int l = 0; l < kNumLegs; ++l) {
    stand_foot_B_[l] = LegForwardKinematics(geometry_, l, nominal_.q_stand.segment<3>(3 * l)) +
                       Vec3(0.0, 0.0, config_.ftg.stance_height);
  }
  history_1_ = static_cast<int>(std::lround(config_.history.delay_1 / config_.physics_dt));
  history_2_ = static_cast<int>(std::lround(config_.history.delay_2 / config_.physics_dt));
  episode_steps_ =
      static_cast<int>(std::lround(config_.termination.episode_length_s / config_.policy_dt()));
  if (episode_steps_ < 1) episode_steps_ = 1;
  spec_.num_envs = config_.num_envs;
  spec_.obs_dim = kObsDim;
  spec_.privileged_dim = PrivilegedDim(config_.observation.height_scan);
  spec_.action_dim = kActionDim;
  for (const char* name : kMetricNames) spec_.metric_names.emplace_back(name);
  slots_.reserve(static_cast<std::size_t>(config_.num_envs));
  for (int i = 0; i < config_.num_envs; ++i) slots_.emplace_back(nominal_);
  info_pool_.resize(static_cast<std::size_t>(config_.num_envs));
  for (auto& info : info_pool_) info.metrics.resize(kNumMetrics);
  info_pool_.reserve(2 * static_cast<std::size_t>(config_.num_envs));
}

LocomotionEnv::~LocomotionEnv() = default;

template <typename Body>
void LocomotionEnv::ParallelForEnvs(const Body& body) {
  arena_.execute([&] { tbb::parallel_for(0, config_.num_envs, [&](int i) { body(i); }); });
}

std::int64_t LocomotionEnv::divergence_count() const {
  std::int64_t n = 0;
  for (const Slot& s : slots_) n += s.divergences;
  return n;
}

void LocomotionEnv::ApplyMasses(Slot* slot) const {
  for (int b = 0; b < engine::kNumBodies; ++b) {
    const engine::Inertia& I = nominal_.inertia[b];
    const double s = slot->state.mass_scale[b];
    slot->model.inertia[b] = {s * I.mass, s * I.h, s * I.I_o};
  }
  if (config_.randomization.payload_mass > 0.0) {
    slot->model.inertia[0] += engine::Inertia::FromMassComInertia(
        config_.randomization.payload_mass, kPayloadOffset, engine::Mat3::Zero());
  }
}

void LocomotionEnv::ResetEnvironment(int env, std::uint64_t episode) {
  Slot& slot = slots_[env];
  EnvState& s = slot.state;
  const terrains::Tile tile = s.tile;
  s = EnvState{};
  s.episode = episode;
  s.tile = tile;
  Stream rng(seed_, env, &s);
  const RandomizationConfig& z = config_.randomization;

  // Design: uniform over the box, rejected until the constraints hold; optional per-leg qbar.
  robots::CamDesign design = z.fixed_design;
  if (z.design_mode == "random") {
    const auto& lo = config_.design_bounds.lower;
    const auto& hi = config_.design_bounds.upper;
    bool found = false;
    for (int k = 0; k < kMaxDesignDraws && !found; ++k) {
      Eigen::Vector4d x;
      for (int i = 0; i < 4; ++i) x[i] = rng.Uniform(lo[i], hi[i]);
      design = robots::CamDesign::FromVector(x);
      found = robots::IsFeasibleCamDesign(config_.cam, design, config_.design_bounds);
    }
    if (!found) throw std::runtime_error("LocomotionEnv: no feasible design in the design space");
  }
  for (int l = 0; l < kNumLegs; ++l) {
    s.designs[l] = design;
    if (z.qbar_jitter <= 0.0) continue;
    for (int k = 0; k < kMaxJitterDraws; ++k) {
      robots::CamDesign d = design;
      d.q_bar += rng.Uniform(-z.qbar_jitter, z.qbar_jitter);
      if (robots::IsFeasibleCamDesign(config_.cam, d, config_.design_bounds)) {
        s.designs[l] = d;
        break;
      }
    }
  }
  robots::SetCamDesign(config_.cam, s.designs, &slot.data);

  // Link masses, in place in this environment's model.
  for (int b = 0; b < engine::kNumBodies; ++b) {
    s.mass_scale[b] = rng.Uniform(1.0 - z.link_mass, 1.0 + z.link_mass);
  }
  ApplyMasses(&slot);

  // Friction, spawn on the tile centre (or randomization.spawn_offset from it) at rest in the
  // standing pose.
  double mu_sum = 0.0;
  for (int l = 0; l < kNumLegs; ++l) {
    slot.data.foot_friction[l] = rng.Uniform(z.friction);
    mu_sum += slot.data.foot_friction[l];
  }
  slot.data.body_friction = mu_sum / kNumLegs;
  s.spawn = curriculum_.TileCentre(s.tile);
  double spawn_x = s.spawn.x(), spawn_y = s.spawn.y();
  if (z.spawn_offset > 0.0) {  // no draws without it: runs without the key keep their streams
    spawn_x += rng.Uniform(-z.spawn_offset, z.spawn_offset);
    spawn_y += rng.Uniform(-z.spawn_offset, z.spawn_offset);
  }
  robots::PlaceStanding(slot.model, curriculum_.world(), spawn_x, spawn_y, &slot.data,
                        config_.spawn_clearance);
  slot.data.time = 0.0;
  slot.data.qd_target.setZero();
  slot.data.tau_feedforward.setZero();
  slot.data.external_force_W.setZero();
  slot.data.external_torque_W.setZero();
  slot.data.tau_motor.setZero();
  slot.data.foot_contact.fill(false);
  for (auto& f : slot.data.foot_force_W) f.setZero();
  for (auto& f : slot.data.body_contact_force_W) f.setZero();

  // Command, push schedule, FTG, histories.
  s.command = {rng.Uniform(z.command_x), rng.Uniform(z.command_y), rng.Uniform(z.command_yaw)};
  s.next_command_time = z.command_resample_s;
  s.next_push_time = rng.Uniform(z.push_interval);
  s.phase = FtgTrotPhases();
  s.frequency.fill(config_.ftg.base_frequency);
  s.target_prev1 = slot.data.q_target;
  s.target_prev2 = slot.data.q_target;
  const VecJ err = slot.data.q_target - slot.data.q.tail<kNumJoints>();
  s.pos_err_ring.fill(err);
  s.vel_ring.fill(VecJ::Zero());
}

void LocomotionEnv::Reset(std::uint64_t seed, ppo::VecEnvOutput* out) {
  seed_ = seed;
  was_reset_ = true;
  for (int i = 0; i < config_.num_envs; ++i) {
    slots_[i].state.tile = curriculum_.InitialTile(i);
    slots_[i].divergences = 0;
    slots_[i].ended = false;
  }
  ParallelForEnvs([&](int i) { ResetEnvironment(i, 0); });
  out->Resize(spec_);
  WriteObservations(&out->obs, &out->privileged);
}

void LocomotionEnv::WriteRows(int env, float* obs, float* privileged) const {
  const Slot& slot = slots_[env];
  const EnvState& s = slot.state;
  ObservationInputs in;
  in.command = s.command;
  in.ftg_phase = s.phase;
  in.ftg_frequency = s.frequency;
  in.ftg_base_frequency = config_.ftg.base_frequency;
  const int h1 = (s.ring_head - history_1_ + kMaxHistory) % kMaxHistory;
  const int h2 = (s.ring_head - history_2_ + kMaxHistory) % kMaxHistory;
  in.joint_pos_err_hist = {s.pos_err_ring[h1], s.pos_err_ring[h2]};
  in.joint_vel_hist = {s.vel_ring[h1], s.vel_ring[h2]};
  in.joint_target_hist = {slot.data.q_target, s.target_prev1};
  WriteObservation(slot.model, slot.data, in, obs);
  WritePrivileged(slot.model, nominal_, slot.data, s.designs, privileged);
  if (config_.observation.height_scan) {
    WriteHeightScan(curriculum_.world(), slot.data, privileged);
  }
}

void LocomotionEnv::WriteObservations(nn::Matrix* obs, nn::Matrix* privileged) const {
  for (int i = 0; i < config_.num_envs; ++i) {
    WriteRows(i, obs->row(i).data(), privileged->row(i).data());
  }
}

void LocomotionEnv::FinishEpisode(int env, bool fell, bool time_out, bool diverged) {
  Slot& slot = slots_[env];
  EnvState& s = slot.state;
  const double mass = slot.model.TotalMass();
  slot.ended = true;
  slot.ended_metrics = {s.metrics.CostOfTorque(mass),
                        s.metrics.MeanTrackingError(),
                        s.metrics.peak_torque,
                        s.metrics.distance,
                        fell ? 1.0 : 0.0,
                        time_out ? 1.0 : 0.0,
                        diverged ? 1.0 : 0.0,
                        s.step * config_.policy_dt(),
                        s.metrics.reward_sum};
  for (int j = 0; j < kNumJoints; ++j) {
    slot.ended_metrics[kPeakTorqueJointMetric + j] = s.metrics.peak_torque_joint[j];
  }
  slot.ended_metrics[kTerrainRowMetric] = s.tile.row;
  if (diverged) {
    ++slot.divergences;
  } else {
    const terrains::Travel travel{s.off_platform_distance, s.metrics.distance,
                                  s.commanded_distance};
    s.tile = curriculum_.NextTile(s.tile, travel, env, s.episode);
  }
  ResetEnvironment(env, s.episode + 1);
}

void LocomotionEnv::StepEnv(int env, const float* action, float* obs, float* privileged,
                            float* reward, std::uint8_t* done, std::uint8_t* time_out) {
  Slot& slot = slots_[env];
  EnvState& s = slot.state;
  engine::Data& d = slot.data;
  const engine::Model& m = slot.model;
  const double dt = config_.physics_dt;
  const double dt_policy = config_.policy_dt();
  const ActionConfig& ac = config_.action;
  slot.ended = false;
  *done = 0;
  *time_out = 0;
  *reward = 0.0f;

  // 1-2. FTG phases and foot targets, IK, action deltas.
  // Actions clipped; a non-finite entry (a broken policy) counts as 0 rather than poisoning the
  // simulation.
  double a[kActionDim];
  for (int k = 0; k < kActionDim; ++k) {
    const double x = action[k];
    a[k] = std::isfinite(x) ? std::clamp(x, -ac.clip, ac.clip) : 0.0;
  }
  s.target_prev2 = s.target_prev1;
  s.target_prev1 = d.q_target;
  for (int l = 0; l < kNumLegs; ++l) {
    s.frequency[l] = std::clamp(config_.ftg.base_frequency + ac.frequency_scale * a[l], 0.0,
                                config_.ftg.max_frequency);
    s.phase[l] = FtgAdvance(s.phase[l], s.frequency[l], dt_policy);
    const Vec3 p_BF =
        stand_foot_B_[l] + Vec3(0.0, 0.0, FtgHeight(s.phase[l], config_.ftg.clearance));
    Vec3 q_leg;
    LegInverseKinematics(geometry_, l, p_BF, &q_leg);
    for (int k = 0; k < 3; ++k)
      d.q_target[3 * l + k] = q_leg[k] + ac.joint_scale * a[4 + 3 * l + k];
  }

  // 3. Commands and pushes on the episode clock.
  const RandomizationConfig& z = config_.randomization;
  Stream rng(seed_, env, &s);
  const double t = s.step * dt_policy;
  if (t >= s.next_command_time) {
    s.command = {rng.Uniform(z.command_x), rng.Uniform(z.command_y), rng.Uniform(z.command_yaw)};
    s.next_command_time += z.command_resample_s;
  }
  if (t >= s.next_push_time) {
    s.push_force_W = rng.Direction() * rng.Uniform(0.0, z.push_force);
    s.push_torque_W = rng.Direction() * rng.Uniform(0.0, z.push_torque);
    s.push_end_time = t + z.push_duration;
    s.next_push_time = t + rng.Uniform(z.push_interval);
  }
  const bool pushing = t < s.push_end_time;
  d.external_force_W = pushing ? s.push_force_W : Vec3::Zero();
  d.external_torque_W = pushing ? s.push_torque_W : Vec3::Zero();

  // 4. Physics.
  const Vec3 p_before = d.q.head<3>();
  const TerminationConfig& tc = config_.termination;
  double torque_sq = 0.0;
  bool diverged = false;
  for (int k = 0; k < config_.substeps; ++k) {
    engine::Step(m, curriculum_.world(), &d);
    diverged = !Finite(d) || d.v.segment<3>(0).norm() > tc.max_base_speed ||
               d.v.segment<3>(3).norm() > tc.max_base_speed ||
               d.v.tail<kNumJoints>().cwiseAbs().maxCoeff() > tc.max_joint_speed ||
               !d.tau_motor.allFinite();
    if (diverged) break;
    s.metrics.AddPhysicsStep(d.tau_motor, dt);
    torque_sq += d.tau_motor.squaredNorm();
    s.ring_head = (s.ring_head + 1) % kMaxHistory;
    s.pos_err_ring[s.ring_head] = d.q_target - d.q.tail<kNumJoints>();
    s.vel_ring[s.ring_head] = d.v.tail<kNumJoints>();
  }
  ++s.step;
  if (diverged) {
    FinishEpisode(env, false, false, true);
    *done = 1;
    WriteRows(env, obs, privileged);
    return;
  }

  // 5. Reward, termination.
  engine::FootJacobians(m, &d);
  RewardInputs in;
  in.command = s.command;
  in.v_B = d.v.segment<3>(0);
  in.w_B = d.v.segment<3>(3);
  in.targets = {d.q_target, s.target_prev1, s.target_prev2};
  in.torque_sq = torque_sq / config_.substeps;
  in.qd = d.v.tail<kNumJoints>();
  in.velocity_limit = m.velocity_limit;
  in.contact = d.foot_contact;
  for (int l = 0; l < kNumLegs; ++l) {
    in.foot_vel_W[l] =
        d.J_foot_base[l] * d.v.head<6>() + d.J_foot_leg[l] * d.v.segment<3>(6 + 3 * l);
  }
  const RewardTerms terms = ComputeRewardTerms(config_.rewards, in);
  const double r = WeightedReward(config_.rewards, terms, dt_policy);
  *reward = static_cast<float>(r);
  const Vec3 p_after = d.q.head<3>();
  const double step_length = (p_after - p_before).head<2>().norm();
  if (curriculum_.OffPlatform(s.spawn, p_after.x(), p_after.y())) {
    s.off_platform_distance += step_length;
  }
  s.metrics.AddPolicyStep(step_length, (s.command.head<2>() - in.v_B.head<2>()).norm(), r);
  s.commanded_distance += s.command.head<2>().norm() * dt_policy;

  const engine::Mat3 R_WB = engine::BaseRotation(d.q);
  bool fell = R_WB(2, 2) < std::cos(tc.max_tilt);
  if (tc.base_contact && d.body_contact_force_W[0].squaredNorm() > 0.0) fell = true;
  for (int l = 0; l < kNumLegs && tc.thigh_contact; ++l) {
    if (d.body_contact_force_W[2 + 3 * l].squaredNorm() > 0.0) fell = true;
  }
  const bool timed_out = !fell && s.step >= episode_steps_;
  if (fell || timed_out) {
    FinishEpisode(env, fell, timed_out, false);
    *done = 1;
    *time_out = timed_out ? 1 : 0;
  }
  WriteRows(env, obs, privileged);
}

void LocomotionEnv::Step(const nn::Matrix& actions, ppo::VecEnvOutput* out) {
  if (!was_reset_) throw std::logic_error("LocomotionEnv::Step: call Reset() first");
  if (actions.rows() != config_.num_envs || actions.cols() != kActionDim) {
    throw std::invalid_argument("LocomotionEnv::Step: actions are " +
                                std::to_string(actions.rows()) + " x " +
                                std::to_string(actions.cols()) + ", expected " +
                                std::to_string(config_.num_envs) + " x 16");
  }
  if (out->obs.rows() != config_.num_envs || out->obs.cols() != kObsDim ||
      out->privileged.rows() != config_.num_envs ||
      out->privileged.cols() != spec_.privileged_dim || out->rewards.size() != config_.num_envs ||
      static_cast<int>(out->dones.size()) != config_.num_envs ||
      static_cast<int>(out->time_outs.size()) != config_.num_envs) {
    out->Resize(spec_);
  }
  // Recycle the EpisodeInfo buffers of the last step (no allocation in the steady state).
  for (auto& info : out->episodes) {
    if (info_pool_.size() < info_pool_.capacity()) info_pool_.push_back(std::move(info));
  }
  out->episodes.clear();
  ParallelForEnvs([&](int i) {
    StepEnv(i, actions.row(i).data(), out->obs.row(i).data(), out->privileged.row(i).data(),
            &out->rewards[i], &out->dones[i], &out->time_outs[i]);
  });
  for (int i = 0; i < config_.num_envs; ++i) {
    if (!slots_[i].ended) continue;
    ppo::EpisodeInfo info;
    if (!info_pool_.empty()) {
      info = std::move(info_pool_.back());
      info_pool_.pop_back();
    }
    info.env = i;
    info.metrics.assign(slots_[i].ended_metrics.begin(), slots_[i].ended_metrics.end());
    out->episodes.push_back(std::move(info));
  }
}

void LocomotionEnv::SaveState(std::string* bytes) const {
  ByteWriter w(bytes);
  for (char c : kMagic) w(c);
  const std::int32_t n = config_.num_envs;
  w(n);
  w(seed_);
  w(was_reset_);
  for (const Slot& slot : slots_) {
    VisitEnv(w, slot.data, slot.state);
    w(slot.divergences);
  }
}

void LocomotionEnv::LoadState(const std::string& bytes) {
  ByteReader r(bytes);
  char magic[8];
  for (char& c : magic) r(c);
  if (std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) {
    throw std::runtime_error("LocomotionEnv::LoadState: not a locomotion-env state");
  }
  std::int32_t n = 0;
  r(n);
  if (n != config_.num_envs) {
    throw std::runtime_error("LocomotionEnv::LoadState: state has " + std::to_string(n) +
                             " environments, this env has " + std::to_string(config_.num_envs));
  }
  r(seed_);
  r(was_reset_);
  for (Slot& slot : slots_) {
    VisitEnv(r, slot.data, slot.state);
    r(slot.divergences);
    ApplyMasses(&slot);
    robots::SetCamDesign(config_.cam, slot.state.designs, &slot.data);
    slot.ended = false;
  }
  if (!r.done()) throw std::runtime_error("LocomotionEnv::LoadState: trailing bytes in state");
}

}  // namespace springbok::env
