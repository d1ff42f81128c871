#include "learning/env/observation.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "engine/kinematics.h"

namespace springbok::env {
namespace {

// Layouts are contiguous and of the documented total size (checked at compile time).
template <std::size_t N>
constexpr bool Contiguous(const std::array<LayoutEntry, N>& layout, int total) {
  int next = 0;
  for (const auto& e : layout) {
    if (e.offset != next) return false;
    next += e.size;
  }
  return next == total;
}
static_assert(Contiguous(kObservationLayout, kObsDim));
static_assert(Contiguous(kPrivilegedLayout, kPrivilegedDim));
static_assert(Contiguous(kActionLayout, kActionDim));
static_assert(kHeightScanEntry.offset == kPrivilegedDim && kHeightScanEntry.size == kHeightScanDim);

// Writes raw[0..size) of entry e: out[offset + i] = scale * (raw_i - shift).
class Writer {
 public:
  explicit Writer(float* out) : out_(out) {}
  void Put(const LayoutEntry& e, int i, double raw) {
    out_[e.offset + i] = e.scale * (static_cast<float>(raw) - e.shift);
  }
  template <typename V>
  void PutVec(const LayoutEntry& e, int first, const V& v) {
    for (int i = 0; i < static_cast<int>(v.size()); ++i) Put(e, first + i, v[i]);
  }

 private:
  float* out_;
};

const LayoutEntry& Obs(int i) { return kObservationLayout[static_cast<std::size_t>(i)]; }
const LayoutEntry& Priv(int i) { return kPrivilegedLayout[static_cast<std::size_t>(i)]; }

}  // namespace

const LayoutEntry& FindEntryImpl(const LayoutEntry* entries, std::size_t n, const char* name) {
  for (std::size_t i = 0; i < n; ++i) {
    if (std::strcmp(entries[i].name, name) == 0) return entries[i];
  }
  throw std::out_of_range(std::string("no layout entry named '") + name + "'");
}

void WriteObservation(const engine::Model& model, const engine::Data& data,
                      const ObservationInputs& in, float* obs) {
  Writer w(obs);
  const engine::Mat3 R_WB = engine::BaseRotation(data.q);
  const engine::Vec3 gravity_B = R_WB.transpose() * engine::Vec3(0.0, 0.0, -1.0);
  const engine::VecJ q = data.q.tail<engine::kNumJoints>();
  const engine::VecJ qd = data.v.tail<engine::kNumJoints>();
  w.PutVec(Obs(0), 0, in.command);
  w.PutVec(Obs(1), 0, gravity_B);
  w.PutVec(Obs(2), 0, data.v.segment<3>(0));
  w.PutVec(Obs(3), 0, data.v.segment<3>(3));
  w.PutVec(Obs(4), 0, q - model.q_stand);
  w.PutVec(Obs(5), 0, qd);
  w.PutVec(Obs(6), 0, data.q_target - q);
  w.PutVec(Obs(7), 0, in.ftg_frequency);
  for (int l = 0; l < engine::kNumLegs; ++l) {
    w.Put(Obs(8), l, std::sin(in.ftg_phase[l]));
    w.Put(Obs(8), engine::kNumLegs + l, std::cos(in.ftg_phase[l]));
  }
  for (int h = 0; h < 2; ++h) {
    w.PutVec(Obs(9), h * engine::kNumJoints, in.joint_pos_err_hist[h]);
    w.PutVec(Obs(10), h * engine::kNumJoints, in.joint_vel_hist[h]);
    w.PutVec(Obs(11), h * engine::kNumJoints, in.joint_target_hist[h] - model.q_stand);
  }
  w.Put(Obs(12), 0, in.ftg_base_frequency);
}

void WritePrivileged(const engine::Model& model, const engine::Model& nominal,
                     const engine::Data& data, const std::array<robots::CamDesign, 4>& designs,
                     float* out) {
  Writer w(out);
  const engine::Mat3 R_BW = engine::BaseRotation(data.q).transpose();
  for (int l = 0; l < engine::kNumLegs; ++l) {
    w.Put(Priv(0), l, data.foot_friction[l]);
    w.Put(Priv(1), l, data.foot_contact[l] ? 1.0 : 0.0);
    w.PutVec(Priv(2), 3 * l, R_BW * data.foot_force_W[l]);
    w.Put(Priv(4), l, designs[l].q_bar);
  }
  w.PutVec(Priv(3), 0, R_BW * data.external_force_W);
  w.PutVec(Priv(3), 3, R_BW * data.external_torque_W);
  w.Put(Priv(4), 4, designs[0].a);
  w.Put(Priv(4), 5, designs[0].b);
  w.Put(Priv(4), 6, designs[0].phi0);
  for (int b = 0; b < engine::kNumBodies; ++b) {
    w.Put(Priv(5), b, model.inertia[b].mass / nominal.inertia[b].mass);
  }
}

void WriteHeightScan(const terrains::Heightfield& terrain, const engine::Data& data, float* out) {
  Writer w(out);
  const engine::Mat3 R_WB = engine::BaseRotation(data.q);
  // Heading: the base x axis projected on the ground plane (a vertical x axis leaves yaw 0).
  const double yaw = std::atan2(R_WB(1, 0), R_WB(0, 0));
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double x_B = data.q[0], y_B = data.q[1], z_B = data.q[2];
  for (int i = 0; i < kHeightScanNx; ++i) {
    const double x = kHeightScanX0 + i * kHeightScanSpacing;
    for (int j = 0; j < kHeightScanNy; ++j) {
      const double y = kHeightScanY0 + j * kHeightScanSpacing;
      const double depth = z_B - terrain.Height(x_B + c * x - s * y, y_B + s * x + c * y);
      w.Put(kHeightScanEntry, i * kHeightScanNy + j,
            std::clamp(depth, kHeightScanMin, kHeightScanMax));
    }
  }
}

}  // namespace springbok::env
