#include "learning/env/config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <variant>

namespace springbok::env {
namespace {

// A view of two doubles that form a range [lo, hi].
struct RangeRef {
  double* lo;
  double* hi;
};

using FieldPtr = std::variant<double*, int*, bool*, std::string*, std::uint64_t*, RangeRef,
                              std::vector<terrains::TerrainType>*>;

struct Field {
  const char* key;
  FieldPtr ptr;
  const char* doc;
};

RangeRef Ref(Range* r) { return {&r->lo, &r->hi}; }

// Every key of EnvConfig, bound to the fields of `c`. The single list that parsing, printing and
// documentation share.
std::vector<Field> Fields(EnvConfig* c) {
  auto& f = c->ftg;
  auto& a = c->action;
  auto& r = c->rewards;
  auto& t = c->termination;
  auto& z = c->randomization;
  auto& k = c->cam;
  auto& b = c->design_bounds;
  auto& cu = c->curriculum;
  return {
      {"task", &c->task, "preset the config starts from (standing, payload, stairs, flat, rough)"},
      {"robot", &c->robot, "anymal_c (built in) or the path of a URDF file"},
      {"num_envs", &c->num_envs, "number of environments N"},
      {"physics_dt", &c->physics_dt, "physics time step (s)"},
      {"substeps", &c->substeps, "physics steps per policy step"},
      {"threads", &c->threads, "TBB threads for stepping (0: TBB default)"},
      {"spawn_clearance", &c->spawn_clearance, "spawn height above standing (m)"},
      {"ftg.base_frequency", &f.base_frequency, "FTG base frequency f0 (Hz)"},
      {"ftg.clearance", &f.clearance, "FTG swing apex height (m)"},
      {"ftg.max_frequency", &f.max_frequency, "FTG per-leg frequency clamp (Hz)"},
      {"ftg.stance_height", &f.stance_height, "nominal foot z offset in B (m)"},
      {"action.frequency_scale", &a.frequency_scale, "Hz per unit of the 4 frequency actions"},
      {"action.joint_scale", &a.joint_scale, "rad per unit of the 12 joint-delta actions"},
      {"action.clip", &a.clip, "actions clipped to [-clip, clip]"},
      {"rewards.tracking_lin_vel", &r.tracking_lin_vel, "weight, exp(-|dv_xy|^2/sigma_lin)"},
      {"rewards.tracking_yaw_rate", &r.tracking_yaw_rate, "weight, exp(-dw_z^2/sigma_yaw)"},
      {"rewards.sigma_lin", &r.sigma_lin, "linear tracking kernel width ((m/s)^2)"},
      {"rewards.sigma_yaw", &r.sigma_yaw, "yaw tracking kernel width ((rad/s)^2)"},
      {"rewards.lin_vel_z", &r.lin_vel_z, "weight of v_z^2"},
      {"rewards.ang_vel_xy", &r.ang_vel_xy, "weight of roll/pitch rate^2"},
      {"rewards.target_acceleration", &r.target_acceleration,
       "weight of |q*_t - 2q*_t-1 + q*_t-2|^2"},
      {"rewards.torque", &r.torque, "weight of sum tau_motor^2"},
      {"rewards.joint_speed_limit", &r.joint_speed_limit, "weight of joint speed over the limit"},
      {"rewards.soft_speed_limit", &r.soft_speed_limit, "fraction of the speed limit that is free"},
      {"rewards.foot_slip", &r.foot_slip, "weight of contact foot speed_xy^2"},
      {"rewards.only_positive", &r.only_positive, "clip each step's reward at 0 from below"},
      {"termination.episode_length_s", &t.episode_length_s, "time-out (s)"},
      {"termination.max_tilt", &t.max_tilt, "base tilt that ends the episode (rad)"},
      {"termination.base_contact", &t.base_contact, "end on base contact"},
      {"termination.thigh_contact", &t.thigh_contact, "end on thigh contact"},
      {"termination.max_base_speed", &t.max_base_speed, "divergence threshold (m/s, rad/s)"},
      {"termination.max_joint_speed", &t.max_joint_speed, "divergence threshold (rad/s)"},
      {"randomization.design_mode", &z.design_mode, "random | fixed"},
      {"randomization.fixed_design.q_bar", &z.fixed_design.q_bar, "fixed design qbar (rad)"},
      {"randomization.fixed_design.a", &z.fixed_design.a, "fixed design a (m)"},
      {"randomization.fixed_design.b", &z.fixed_design.b, "fixed design b (m)"},
      {"randomization.fixed_design.phi0", &z.fixed_design.phi0, "fixed design phi0 (rad)"},
      {"randomization.qbar_jitter", &z.qbar_jitter, "per-leg qbar jitter U(-j, j) (rad)"},
      {"randomization.friction", Ref(&z.friction), "foot friction range"},
      {"randomization.push_force", &z.push_force, "max push force (N)"},
      {"randomization.push_torque", &z.push_torque, "max push torque (N m)"},
      {"randomization.push_interval", Ref(&z.push_interval), "time between pushes (s)"},
      {"randomization.push_duration", &z.push_duration, "push duration (s)"},
      {"randomization.link_mass", &z.link_mass, "link mass scale half-range (fraction)"},
      {"randomization.payload_mass", &z.payload_mass, "payload on the base (kg)"},
      {"randomization.command_x", Ref(&z.command_x), "forward velocity command (m/s)"},
      {"randomization.command_y", Ref(&z.command_y), "lateral velocity command (m/s)"},
      {"randomization.command_yaw", Ref(&z.command_yaw), "yaw rate command (rad/s)"},
      {"randomization.command_resample_s", &z.command_resample_s, "command resampling period (s)"},
      {"randomization.spawn_offset", &z.spawn_offset,
       "spawn point offset from the tile centre, U[-s, s] in x and y (m)"},
      {"history.delay_1", &c->history.delay_1, "first history delay (s)"},
      {"history.delay_2", &c->history.delay_2, "second history delay (s)"},
      {"observation.height_scan", &c->observation.height_scan,
       "privileged terrain height scan (135 values) for the teacher"},
      {"cam.spring_stiffness", &k.spring_stiffness, "knee spring stiffness k_s (N/m)"},
      {"cam.anchor_x", &k.p_KA[0], "spring anchor x in the knee frame (m)"},
      {"cam.anchor_y", &k.p_KA[1], "spring anchor y in the knee frame (m)"},
      {"cam.max_spring_force", &k.max_spring_force, "rated spring force (N)"},
      {"cam.max_spring_travel", &k.max_spring_travel, "rated spring travel (m)"},
      {"design_bounds.q_bar", RangeRef{&b.lower[0], &b.upper[0]}, "qbar bounds (rad)"},
      {"design_bounds.a", RangeRef{&b.lower[1], &b.upper[1]}, "a bounds (m)"},
      {"design_bounds.b", RangeRef{&b.lower[2], &b.upper[2]}, "b bounds (m)"},
      {"design_bounds.phi0", RangeRef{&b.lower[3], &b.upper[3]}, "phi0 bounds (rad)"},
      {"curriculum.num_rows", &cu.num_rows, "difficulty rows"},
      {"curriculum.columns", &cu.columns, "terrain type per column"},
      {"curriculum.tile_size", &cu.tile_size, "tile side (m)"},
      {"curriculum.cell_size", &cu.cell_size, "heightfield cell (m)"},
      {"curriculum.border", &cu.border, "flat border (m)"},
      {"curriculum.platform_size", &cu.platform_size, "spawn platform side (m)"},
      {"curriculum.max_init_row", &cu.max_init_row, "initial rows in [min_init_row, max_init_row]"},
      {"curriculum.min_init_row", &cu.min_init_row, "lowest initial row (= max: one row)"},
      {"curriculum.seed", &cu.seed, "terrain seed"},
  };
}

std::string Where(std::string_view source) {
  return source.empty() ? std::string("config") : std::string(source);
}

std::string Num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

// "[lo, hi]", built by appending (GCC 12 warns falsely on chains of temporaries, -Wrestrict).
std::string RangeText(double lo, double hi) {
  std::string s = "[";
  s += Num(lo);
  s += ", ";
  s += Num(hi);
  s += "]";
  return s;
}

std::string ValueString(const FieldPtr& p) {
  struct Visitor {
    std::string operator()(double* x) const { return Num(*x); }
    std::string operator()(int* x) const { return std::to_string(*x); }
    std::string operator()(bool* x) const { return *x ? "true" : "false"; }
    std::string operator()(std::string* x) const {  // quoted where YAML needs it (a path)
      YAML::Emitter e;
      e << *x;
      return e.c_str();
    }
    std::string operator()(std::uint64_t* x) const { return std::to_string(*x); }
    std::string operator()(RangeRef x) const { return RangeText(*x.lo, *x.hi); }
    std::string operator()(std::vector<terrains::TerrainType>* x) const {
      std::string s = "[";
      for (std::size_t i = 0; i < x->size(); ++i) {
        s += (i ? ", " : "") + std::string(terrains::TerrainTypeName((*x)[i]));
      }
      return s + "]";
    }
  };
  return std::visit(Visitor{}, p);
}

[[noreturn]] void Fail(std::string_view source, std::string_view key, const std::string& value,
                       const std::string& why) {
  throw ConfigError(Where(source) + ": key '" + std::string(key) + "' = " + value + ": " + why);
}

std::string NodeText(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

template <typename T>
T As(const YAML::Node& n, std::string_view source, std::string_view key, const char* type) {
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    Fail(source, key, NodeText(n), std::string("expected ") + type);
  }
}

void Assign(const Field& field, const YAML::Node& n, std::string_view source) {
  const std::string_view key = field.key;
  struct Visitor {
    const YAML::Node& n;
    std::string_view source, key;
    void operator()(double* x) const {
      *x = As<double>(n, source, key, "a number");
      if (!std::isfinite(*x)) Fail(source, key, NodeText(n), "expected a finite number");
    }
    void operator()(int* x) const { *x = As<int>(n, source, key, "an integer"); }
    void operator()(bool* x) const { *x = As<bool>(n, source, key, "true or false"); }
    void operator()(std::string* x) const { *x = As<std::string>(n, source, key, "a string"); }
    void operator()(std::uint64_t* x) const {
      *x = As<std::uint64_t>(n, source, key, "a non-negative integer");
    }
    void operator()(RangeRef x) const {
      if (!n.IsSequence() || n.size() != 2) Fail(source, key, NodeText(n), "expected [lo, hi]");
      *x.lo = As<double>(n[0], source, key, "a number");
      *x.hi = As<double>(n[1], source, key, "a number");
    }
    void operator()(std::vector<terrains::TerrainType>* x) const {
      if (!n.IsSequence()) Fail(source, key, NodeText(n), "expected a list of terrain types");
      x->clear();
      for (const auto& e : n) {
        try {
          x->push_back(terrains::ParseTerrainType(As<std::string>(e, source, key, "a name")));
        } catch (const std::invalid_argument& err) {
          Fail(source, key, NodeText(n), err.what());
        }
      }
    }
  };
  std::visit(Visitor{n, source, key}, field.ptr);
}

// A configuration has a few hundred keys; aliases can make a tiny file expand to billions (an
// alias of a mapping of aliases ...), so the walk below gives up past this many.
constexpr int kMaxConfigKeys = 10000;

// Keys of the mapping `map` under `prefix`: each at most once in one mapping, and each leaf (a
// value that is not a mapping) at most once however it is spelt, dotted or nested.
void CheckUniqueKeys(const YAML::Node& map, const std::string& prefix, std::string_view source,
                     std::set<std::string>* leaves, int* visited) {
  std::set<std::string> here;
  for (const auto& kv : map) {
    if (++*visited > kMaxConfigKeys) {
      throw ConfigError(Where(source) + ": more than " + std::to_string(kMaxConfigKeys) +
                        " keys (with aliases expanded); not a configuration");
    }
    const std::string key = prefix + As<std::string>(kv.first, source, prefix + "?", "a key");
    if (!here.insert(key).second) Fail(source, key, NodeText(kv.second), "given twice");
    if (kv.second.IsMap()) {
      CheckUniqueKeys(kv.second, key + ".", source, leaves, visited);
    } else if (!leaves->insert(key).second) {
      Fail(source, key, NodeText(kv.second), "given twice (dotted and nested)");
    }
  }
}

// Applies every (dotted key, value) of `node` under `prefix` to the fields.
void ApplyNode(const YAML::Node& node, const std::string& prefix, std::vector<Field>& fields,
               std::string_view source) {
  for (const auto& kv : node) {
    const std::string key = prefix + kv.first.as<std::string>();
    if (key == "task") continue;  // handled first
    Field* match = nullptr;
    for (Field& f : fields) {
      if (key == f.key) match = &f;
    }
    if (match != nullptr) {
      Assign(*match, kv.second, source);
    } else if (kv.second.IsMap()) {
      ApplyNode(kv.second, key + ".", fields, source);
    } else {
      Fail(source, key, NodeText(kv.second),
           "unknown key (springbok train --list-keys lists them)");
    }
  }
}

void CheckPositive(std::string_view source, const char* key, double x) {
  if (!(x > 0.0) || !std::isfinite(x)) Fail(source, key, Num(x), "must be finite and > 0");
}
void CheckNonNegative(std::string_view source, const char* key, double x) {
  if (!(x >= 0.0) || !std::isfinite(x)) Fail(source, key, Num(x), "must be finite and >= 0");
}
void CheckRange(std::string_view source, const char* key, const Range& r, bool non_negative) {
  const std::string v = RangeText(r.lo, r.hi);
  if (!std::isfinite(r.lo) || !std::isfinite(r.hi)) Fail(source, key, v, "must be finite");
  if (r.lo > r.hi) Fail(source, key, v, "empty range (lo > hi)");
  if (non_negative && r.lo < 0.0) Fail(source, key, v, "must not be negative");
}

}  // namespace

const std::vector<std::string>& TaskNames() {
  static const std::vector<std::string> names = {"standing", "payload", "stairs", "flat", "rough"};
  return names;
}

EnvConfig TaskConfig(std::string_view task) {
  using terrains::TerrainType;
  EnvConfig c;
  c.task = std::string(task);
  c.curriculum.columns = {TerrainType::kFlat};
  c.curriculum.num_rows = 1;
  c.curriculum.max_init_row = 0;
  if (task == "flat") return c;
  if (task == "standing") {
    c.randomization.command_x = {0.0, 0.0};
    c.randomization.command_y = {0.0, 0.0};
    c.randomization.command_yaw = {0.0, 0.0};
    return c;
  }
  if (task == "payload") {
    c.randomization.payload_mass = 20.0;
    return c;
  }
  if (task == "stairs") {
    c.curriculum.columns = {TerrainType::kStairsUp, TerrainType::kStairsDown};
    c.curriculum.num_rows = 10;
    c.curriculum.max_init_row = 4;
    c.observation.height_scan = true;
    return c;
  }
  if (task == "rough") {
    c.curriculum.columns = {TerrainType::kSteppingStones, TerrainType::kFlat, TerrainType::kRough};
    c.curriculum.num_rows = 10;
    c.curriculum.max_init_row = 4;
    c.observation.height_scan = true;
    return c;
  }
  std::string valid;
  for (const auto& n : TaskNames()) valid += (valid.empty() ? "" : ", ") + n;
  throw ConfigError("unknown task '" + std::string(task) + "' (valid: " + valid + ")");
}

void ValidateEnvConfig(const EnvConfig& c, std::string_view s) {
  if (c.robot.empty()) Fail(s, "robot", "''", "expected anymal_c or the path of a URDF file");
  if (c.num_envs < 1 || c.num_envs > kMaxEnvs) {
    Fail(s, "num_envs", std::to_string(c.num_envs),
         "must be in [1, " + std::to_string(kMaxEnvs) + "]");
  }
  CheckPositive(s, "physics_dt", c.physics_dt);
  if (c.physics_dt > kMaxPhysicsDt) {
    Fail(s, "physics_dt", Num(c.physics_dt), "must be at most " + Num(kMaxPhysicsDt) + " s");
  }
  if (c.substeps < 1) Fail(s, "substeps", std::to_string(c.substeps), "must be >= 1");
  if (c.threads < 0 || c.threads > kMaxThreads) {
    Fail(s, "threads", std::to_string(c.threads),
         "must be in [0, " + std::to_string(kMaxThreads) + "]");
  }
  CheckNonNegative(s, "spawn_clearance", c.spawn_clearance);
  CheckPositive(s, "ftg.base_frequency", c.ftg.base_frequency);
  CheckNonNegative(s, "ftg.clearance", c.ftg.clearance);
  CheckPositive(s, "ftg.max_frequency", c.ftg.max_frequency);
  CheckNonNegative(s, "action.frequency_scale", c.action.frequency_scale);
  CheckNonNegative(s, "action.joint_scale", c.action.joint_scale);
  CheckPositive(s, "action.clip", c.action.clip);
  CheckPositive(s, "rewards.sigma_lin", c.rewards.sigma_lin);
  CheckPositive(s, "rewards.sigma_yaw", c.rewards.sigma_yaw);
  CheckPositive(s, "rewards.soft_speed_limit", c.rewards.soft_speed_limit);
  CheckPositive(s, "termination.episode_length_s", c.termination.episode_length_s);
  if (c.termination.episode_length_s > kMaxEpisodeLength) {
    Fail(s, "termination.episode_length_s", Num(c.termination.episode_length_s),
         "must be at most " + Num(kMaxEpisodeLength) + " s");
  }
  CheckPositive(s, "termination.max_tilt", c.termination.max_tilt);
  CheckPositive(s, "termination.max_base_speed", c.termination.max_base_speed);
  CheckPositive(s, "termination.max_joint_speed", c.termination.max_joint_speed);
  const auto& z = c.randomization;
  if (z.design_mode != "random" && z.design_mode != "fixed") {
    Fail(s, "randomization.design_mode", z.design_mode, "must be 'random' or 'fixed'");
  }
  if (z.design_mode == "fixed") {
    try {
      robots::CheckCamDesign(c.cam, z.fixed_design, c.design_bounds);
    } catch (const std::invalid_argument& e) {
      const auto d = z.fixed_design;
      Fail(s, "randomization.fixed_design",
           "[" + Num(d.q_bar) + ", " + Num(d.a) + ", " + Num(d.b) + ", " + Num(d.phi0) + "]",
           std::string("outside the design space: ") + e.what());
    }
  }
  CheckNonNegative(s, "randomization.qbar_jitter", z.qbar_jitter);
  CheckRange(s, "randomization.friction", z.friction, true);
  CheckNonNegative(s, "randomization.push_force", z.push_force);
  CheckNonNegative(s, "randomization.push_torque", z.push_torque);
  CheckRange(s, "randomization.push_interval", z.push_interval, true);
  if (!(z.push_interval.lo > 0.0)) {
    Fail(s, "randomization.push_interval", Num(z.push_interval.lo), "lo must be > 0");
  }
  CheckNonNegative(s, "randomization.push_duration", z.push_duration);
  CheckNonNegative(s, "randomization.link_mass", z.link_mass);
  if (z.link_mass >= 1.0) Fail(s, "randomization.link_mass", Num(z.link_mass), "must be < 1");
  CheckNonNegative(s, "randomization.payload_mass", z.payload_mass);
  CheckRange(s, "randomization.command_x", z.command_x, false);
  CheckRange(s, "randomization.command_y", z.command_y, false);
  CheckRange(s, "randomization.command_yaw", z.command_yaw, false);
  CheckPositive(s, "randomization.command_resample_s", z.command_resample_s);
  // History delays: whole, increasing numbers of physics steps.
  const double n1 = c.history.delay_1 / c.physics_dt, n2 = c.history.delay_2 / c.physics_dt;
  if (!(n1 >= 1.0) || std::abs(n1 - std::round(n1)) > 1e-6 || n1 > 16) {
    Fail(s, "history.delay_1", Num(c.history.delay_1),
         "must be 1..16 whole physics steps of " + Num(c.physics_dt) + " s");
  }
  if (!(n2 > n1) || std::abs(n2 - std::round(n2)) > 1e-6 || n2 > 16) {
    Fail(s, "history.delay_2", Num(c.history.delay_2),
         "must be a whole number of physics steps > delay_1, at most 16");
  }
  CheckPositive(s, "cam.spring_stiffness", c.cam.spring_stiffness);
  const char* names[4] = {"design_bounds.q_bar", "design_bounds.a", "design_bounds.b",
                          "design_bounds.phi0"};
  for (int i = 0; i < 4; ++i) {
    CheckRange(s, names[i], {c.design_bounds.lower[i], c.design_bounds.upper[i]}, i == 1 || i == 2);
  }
  if (c.curriculum.columns.empty()) Fail(s, "curriculum.columns", "[]", "must not be empty");
  if (c.curriculum.num_rows < 1) {
    Fail(s, "curriculum.num_rows", std::to_string(c.curriculum.num_rows), "must be >= 1");
  }
  CheckPositive(s, "curriculum.tile_size", c.curriculum.tile_size);
  CheckPositive(s, "curriculum.cell_size", c.curriculum.cell_size);
  CheckNonNegative(s, "curriculum.border", c.curriculum.border);
  CheckNonNegative(s, "curriculum.platform_size", c.curriculum.platform_size);
  CheckNonNegative(s, "randomization.spawn_offset", c.randomization.spawn_offset);
  if (c.randomization.spawn_offset > 0.5 * c.curriculum.platform_size) {
    Fail(s, "randomization.spawn_offset", Num(c.randomization.spawn_offset),
         "must be at most half of curriculum.platform_size (" + Num(c.curriculum.platform_size) +
             " m)");
  }
}

void CheckConfigYaml(const std::string& yaml, std::string_view source) {
  std::vector<YAML::Node> documents;
  try {
    documents = YAML::LoadAll(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(Where(source) + ": not valid YAML: " + e.what());
  }
  // Empty documents (a trailing "---", or one holding only comments) do not count.
  std::erase_if(documents, [](const YAML::Node& d) { return d.IsNull(); });
  if (documents.size() > 1) {
    throw ConfigError(Where(source) + ": " + std::to_string(documents.size()) +
                      " YAML documents (---); a configuration is one mapping");
  }
  if (documents.size() == 1 && documents[0].IsMap()) {
    std::set<std::string> leaves;
    int visited = 0;
    CheckUniqueKeys(documents[0], "", source, &leaves, &visited);
  }
}

EnvConfig ParseEnvConfig(const std::string& yaml, std::string_view source, const EnvConfig& base) {
  CheckConfigYaml(yaml, source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(Where(source) + ": not valid YAML: " + e.what());
  }
  if (root.IsNull()) {
    ValidateEnvConfig(base, source);
    return base;
  }
  if (!root.IsMap()) throw ConfigError(Where(source) + ": expected a mapping of keys at the top");
  EnvConfig c = base;
  if (root["task"]) {
    const std::string task = As<std::string>(root["task"], source, "task", "a string");
    try {
      c = TaskConfig(task);
    } catch (const ConfigError& e) {
      Fail(source, "task", task, e.what());
    }
  }
  std::vector<Field> fields = Fields(&c);
  ApplyNode(root, "", fields, source);
  ValidateEnvConfig(c, source);
  return c;
}

EnvConfig LoadEnvConfig(const std::string& path, const EnvConfig& base) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the config file");
  std::stringstream text;
  text << in.rdbuf();
  return ParseEnvConfig(text.str(), path, base);
}

std::vector<ConfigFieldInfo> ConfigFieldTable() {
  EnvConfig c;
  std::vector<ConfigFieldInfo> out;
  for (const Field& f : Fields(&c)) out.push_back({f.key, ValueString(f.ptr), f.doc});
  return out;
}

std::string ToYaml(const EnvConfig& config) {
  EnvConfig c = config;
  std::string out;
  for (const Field& f : Fields(&c)) out += std::string(f.key) + ": " + ValueString(f.ptr) + "\n";
  return out;
}

}  // namespace springbok::env
