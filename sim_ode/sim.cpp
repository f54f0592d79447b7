#include "sim.hpp"

#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>

#include <ode/ode.h>

#include "geometry.hpp"

namespace ffm {

namespace {

void init_ode_once() {
  static std::once_flag once;
  std::call_once(once, [] { dInitODE2(0); });
}

struct Frame {                 // world-from-link rigid transform
  Mat3 rot = Mat3::Identity();
  Vec3 pos = Vec3::Zero();
};

std::string str(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

void require_finite(const Vec3& v, const std::string& name) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(v[i])) throw std::invalid_argument("scenario " + name + "[" + std::to_string(i) + "] is not finite: " + str(v[i]));
  }
}

uint64_t splitmix64(uint64_t* x) {
  uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

}  // namespace

Vec3 target_pos_at(const Scenario& s, double t) { return s.target_pos + s.target_lin_vel * t; }
Quat target_quat_at(const Scenario& s, double t) {
  return sign_fixed(integrate_world_rate(s.target_quat.normalized(), s.target_ang_vel, t));
}

Box default_base_box() {
  Box b;
  b.half_extent = Vec3::Constant(0.375);
  return b;
}

namespace {
double box_distance(const Box& b, const Vec3& p) {  // 0 inside
  const Vec3 d = ((p - b.centre).cwiseAbs() - b.half_extent).cwiseMax(0.0);
  return d.norm();
}
}  // namespace

void validate(const Scenario& s, const Box& base) {
  for (int i = 0; i < kNumJoints; ++i) {
    const double q = s.initial_joint_pos[i];
    if (!std::isfinite(q) || std::abs(q) > 2.0 * M_PI) {
      throw std::invalid_argument("scenario initial_joint_pos[" + std::to_string(i) + "] must be finite and within +-2 pi rad, got " + str(q));
    }
  }
  require_finite(s.target_pos, "target_pos");
  require_finite(s.target_lin_vel, "target_lin_vel");
  require_finite(s.target_ang_vel, "target_ang_vel");
  require_finite(s.obstacle_pos, "obstacle_pos");
  const Eigen::Vector4d q = s.target_quat.coeffs();
  if (!q.allFinite() || q.norm() < 1e-6) throw std::invalid_argument("scenario target_quat must be finite and non-zero");
  if (std::abs(q.norm() - 1.0) > 1e-2) {
    throw std::invalid_argument("scenario target_quat must be a unit quaternion (norm " + str(q.norm()) + ")");
  }
  if (!(s.target_radius > 0.0) || !(s.target_radius < 10.0)) throw std::invalid_argument("scenario target_radius must be in (0, 10) m, got " + str(s.target_radius));
  if (!(s.obstacle_radius > 0.0) || !(s.obstacle_radius < 10.0)) throw std::invalid_argument("scenario obstacle_radius must be in (0, 10) m, got " + str(s.obstacle_radius));
  if (s.target_pos.norm() > 100.0) throw std::invalid_argument("scenario target_pos must be within 100 m of the origin, got norm " + str(s.target_pos.norm()));
  if (s.obstacle_pos.norm() > 100.0) throw std::invalid_argument("scenario obstacle_pos must be within 100 m of the origin, got norm " + str(s.obstacle_pos.norm()));
  if (s.target_lin_vel.norm() > 1.0) throw std::invalid_argument("scenario target_lin_vel must be at most 1 m/s, got " + str(s.target_lin_vel.norm()));
  if (s.target_ang_vel.norm() > 2.0 * M_PI) throw std::invalid_argument("scenario target_ang_vel must be at most 2 pi rad/s, got " + str(s.target_ang_vel.norm()));
  const std::string base_text = " overlaps the base (its " + str(2.0 * base.half_extent.x()) + " m box at the origin at the start)";
  if (box_distance(base, s.target_pos) < s.target_radius) {
    throw std::invalid_argument("scenario target_pos: the target sphere (radius " + str(s.target_radius) + " m)" + base_text);
  }
  if (box_distance(base, s.obstacle_pos) < s.obstacle_radius) {
    throw std::invalid_argument("scenario obstacle_pos: the obstacle sphere (radius " + str(s.obstacle_radius) + " m)" + base_text);
  }
  const double gap = (s.target_pos - s.obstacle_pos).norm() - s.target_radius - s.obstacle_radius;
  if (gap < 0.0) {
    throw std::invalid_argument("scenario target_pos: the target sphere overlaps the obstacle sphere (centres " +
                                str((s.target_pos - s.obstacle_pos).norm()) + " m apart, radii " + str(s.target_radius) + " and " +
                                str(s.obstacle_radius) + " m)");
  }
}

void validate(const SimConfig& c) {
  if (!(c.control_dt > 0.0) || !(c.control_dt <= 1.0)) throw std::invalid_argument("config control_dt must be in (0, 1] s, got " + str(c.control_dt));
  if (!(c.max_substep > 0.0) || !(c.max_substep <= 1e-3 + 1e-15)) throw std::invalid_argument("config substep must be in (0, 1e-3] s, got " + str(c.max_substep));
  if (!(c.sensor.noise_amplitude >= 0.0) || !(c.sensor.noise_amplitude < 1.0)) throw std::invalid_argument("config noise_amplitude must be in [0, 1), got " + str(c.sensor.noise_amplitude));
}

Simulator::Simulator(const RobotModel& model, const SimConfig& config) : model_(model), config_(config) {
  validate(config_);
  if (model_.num_links() != kNumJoints + 1) throw std::invalid_argument("robot model must have 7 links");
  init_ode_once();
  substeps_ = static_cast<int>(std::ceil(config_.control_dt / config_.max_substep - 1e-9));
  reset(Scenario{}, 0);
}

Simulator::~Simulator() {
  destroy_world();
  if (threading_) dThreadingFreeImplementation(threading_);
}

void Simulator::destroy_world() {
  if (world_) dWorldDestroy(world_);  // destroys its bodies and joints too
  world_ = nullptr;
  bodies_.clear();
  hinges_.clear();
}

void Simulator::build_bodies(const Joints& q0) {
  destroy_world();
  world_ = dWorldCreate();
  dWorldSetGravity(world_, 0, 0, 0);
  if (!threading_) threading_ = dThreadingAllocateSelfThreadedImplementation();
  dWorldSetStepThreadingImplementation(world_, dThreadingImplementationGetFunctions(threading_), threading_);
  std::vector<Frame> frames(model_.links.size());
  for (int j = 0; j < kNumJoints; ++j) {
    const Joint& jt = model_.joints[j];
    const Frame& parent = frames[j];
    Frame& child = frames[j + 1];
    const Mat3 joint_rot = jt.origin_rot * Eigen::AngleAxisd(q0[j], jt.axis).toRotationMatrix();
    child.pos = parent.pos + parent.rot * jt.origin_xyz;
    child.rot = parent.rot * joint_rot;
  }
  for (int i = 0; i < model_.num_links(); ++i) {
    const Link& l = model_.links[i];
    dBodyID b = dBodyCreate(world_);
    const Vec3 com = frames[i].pos + frames[i].rot * l.com;
    dBodySetPosition(b, com.x(), com.y(), com.z());
    dMatrix3 r;
    for (int row = 0; row < 3; ++row) {
      for (int col = 0; col < 3; ++col) r[row * 4 + col] = frames[i].rot(row, col);
      r[row * 4 + 3] = 0;
    }
    dBodySetRotation(b, r);
    dMass m;
    dMassSetParameters(&m, l.mass, 0, 0, 0, l.inertia(0, 0), l.inertia(1, 1), l.inertia(2, 2), l.inertia(0, 1), l.inertia(0, 2), l.inertia(1, 2));
    dBodySetMass(b, &m);
    dBodySetGyroscopicMode(b, 1);
    dBodySetAutoDisableFlag(b, 0);
    bodies_.push_back(b);
  }
  for (int j = 0; j < kNumJoints; ++j) {
    dJointID h = dJointCreateHinge(world_, nullptr);
    // child as body 1: ODE's hinge angle is body 1 relative to body 2 and +torque acts on body 1,
    // which is the URDF convention (SPEC section 4, "ODE sign trap").
    dJointAttach(h, bodies_[j + 1], bodies_[j]);
    const Vec3 anchor = frames[j + 1].pos;
    const Vec3 axis = frames[j + 1].rot * model_.joints[j].axis;
    dJointSetHingeAnchor(h, anchor.x(), anchor.y(), anchor.z());
    dJointSetHingeAxis(h, axis.x(), axis.y(), axis.z());
    hinges_.push_back(h);
  }
}

void Simulator::reset(const Scenario& scenario, uint64_t seed) {
  validate(scenario, model_.links[0].has_box ? model_.links[0].box : default_base_box());
  scenario_ = scenario;
  scenario_.target_quat = sign_fixed(scenario.target_quat);
  q0_ = scenario_.initial_joint_pos;
  build_bodies(q0_);
  hinge_raw_prev_.fill(0.0);
  hinge_turns_.fill(0.0);
  applied_.fill(0.0);
  time_ = 0.0;
  steps_ = 0;
  nonfinite_torques_ = 0;
  target_pos_ = target_pos_at(scenario_, 0.0);
  target_quat_ = target_quat_at(scenario_, 0.0);
  uint64_t s = seed;
  for (auto& word : rng_) word = splitmix64(&s);
  sample_sensor();
}

void Simulator::step_delayed(const Joints& torque, double delay_s) {
  if (!(delay_s >= 0.0 && delay_s < config_.control_dt)) {  // also refuses NaN
    throw std::invalid_argument("step delay " + std::to_string(delay_s) + " s: expected 0 <= delay < control_dt (" +
                                std::to_string(config_.control_dt) + " s)");
  }
  const Joints held = applied_;  // what the plant has been given so far
  for (int j = 0; j < kNumJoints; ++j) {
    double u = torque[j];
    if (!std::isfinite(u)) { u = 0.0; ++nonfinite_torques_; }
    const double lim = model_.joints[j].effort_limit;
    applied_[j] = std::clamp(u, -lim, lim);
  }
  const double h = substep();
  const int held_substeps = std::min(substeps_, static_cast<int>(std::llround(delay_s / h)));
  for (int k = 0; k < substeps_; ++k) {
    // ODE clears accumulated torques after each step, so the zero-order hold re-applies them.
    const Joints& u = (k < held_substeps) ? held : applied_;
    for (int j = 0; j < kNumJoints; ++j) dJointAddHingeTorque(hinges_[j], u[j]);
    dWorldStep(world_, h);
  }
  update_joint_unwrap();
  ++steps_;
  time_ = steps_ * config_.control_dt;
  target_pos_ = target_pos_at(scenario_, time_);
  target_quat_ = target_quat_at(scenario_, time_);
  sample_sensor();
}

void Simulator::update_joint_unwrap() {
  // ODE reports hinge angles in (-pi, pi]; a joint moving less than pi per control step is unwrapped exactly.
  for (int j = 0; j < kNumJoints; ++j) {
    const double raw = dJointGetHingeAngle(hinges_[j]);
    double delta = raw - hinge_raw_prev_[j];
    if (delta > M_PI) hinge_turns_[j] -= 2.0 * M_PI;
    else if (delta < -M_PI) hinge_turns_[j] += 2.0 * M_PI;
    hinge_raw_prev_[j] = raw;
  }
}

double Simulator::uniform_pm1() {
  // xoshiro256**: fixed, portable, seeded per episode (std distributions differ between libraries).
  const uint64_t result = rotl(rng_[1] * 5, 7) * 9;
  const uint64_t t = rng_[1] << 17;
  rng_[2] ^= rng_[0]; rng_[3] ^= rng_[1]; rng_[1] ^= rng_[2]; rng_[0] ^= rng_[3];
  rng_[2] ^= t; rng_[3] = rotl(rng_[3], 45);
  return static_cast<double>(result >> 11) * 0x1.0p-53 * 2.0 - 1.0;
}

void Simulator::sample_sensor() {
  meas_target_pos_ = target_pos_;
  meas_target_quat_ = target_quat_;
  meas_obstacle_pos_ = scenario_.obstacle_pos;
  if (!config_.sensor.noise_on) return;
  const double a = config_.sensor.noise_amplitude;
  auto noisy3 = [&](const Vec3& v) { Vec3 out; for (int i = 0; i < 3; ++i) out[i] = v[i] * (1.0 + a * uniform_pm1()); return out; };
  auto noisy_quat = [&](const Quat& q) {
    Eigen::Vector4d c = q.coeffs();
    for (int i = 0; i < 4; ++i) c[i] *= 1.0 + a * uniform_pm1();
    Quat out; out.coeffs() = c;
    return sign_fixed(out);
  };
  if (config_.sensor.ee_relative) {
    // A camera on the EE sees the target and obstacle relative to itself: the noise shrinks as it closes in.
    const Vec3 pe = ee_pos();
    const Quat qe = ee_quat();
    meas_target_pos_ = pe + noisy3(target_pos_ - pe);
    meas_target_quat_ = sign_fixed(qe * noisy_quat(qe.conjugate() * target_quat_));
    meas_obstacle_pos_ = pe + noisy3(scenario_.obstacle_pos - pe);
  } else {
    meas_target_pos_ = noisy3(target_pos_);
    meas_target_quat_ = noisy_quat(target_quat_);
    meas_obstacle_pos_ = noisy3(scenario_.obstacle_pos);
  }
}

namespace {
Vec3 to_vec3(const dReal* p) { return Vec3(p[0], p[1], p[2]); }
Mat3 to_mat3(const dReal* r) {
  Mat3 m;
  for (int row = 0; row < 3; ++row) for (int col = 0; col < 3; ++col) m(row, col) = r[row * 4 + col];
  return m;
}
}  // namespace

Vec3 Simulator::link_com(int link) const { return to_vec3(dBodyGetPosition(bodies_.at(link))); }
Quat Simulator::link_frame_quat(int link) const { return sign_fixed(Quat(to_mat3(dBodyGetRotation(bodies_.at(link))))); }
Vec3 Simulator::link_frame_pos(int link) const {
  return link_com(link) - to_mat3(dBodyGetRotation(bodies_.at(link))) * model_.links.at(link).com;
}
Vec3 Simulator::base_pos() const { return link_frame_pos(0); }
Quat Simulator::base_quat() const { return link_frame_quat(0); }
Vec3 Simulator::base_lin_vel() const {
  // velocity of the base link frame origin (equal to its CoM velocity here, since the base CoM is its origin)
  dVector3 v;
  const Vec3 p = base_pos();
  dBodyGetPointVel(bodies_[0], p.x(), p.y(), p.z(), v);
  return to_vec3(v);
}
Vec3 Simulator::base_ang_vel() const { return to_vec3(dBodyGetAngularVel(bodies_[0])); }

Joints Simulator::joint_pos() const {
  Joints q;
  for (int j = 0; j < kNumJoints; ++j) q[j] = q0_[j] + dJointGetHingeAngle(hinges_[j]) + hinge_turns_[j];
  return q;
}
Joints Simulator::joint_vel() const {
  Joints qd;
  for (int j = 0; j < kNumJoints; ++j) qd[j] = dJointGetHingeAngleRate(hinges_[j]);
  return qd;
}

Vec3 Simulator::ee_pos() const {
  const int last = kNumJoints;
  return link_frame_pos(last) + to_mat3(dBodyGetRotation(bodies_[last])) * model_.tcp_xyz;
}
Quat Simulator::ee_quat() const {
  const int last = kNumJoints;
  return sign_fixed(Quat(to_mat3(dBodyGetRotation(bodies_[last])) * model_.tcp_rot));
}
Vec3 Simulator::ee_lin_vel() const {
  dVector3 v;
  const Vec3 p = ee_pos();
  dBodyGetPointVel(bodies_[kNumJoints], p.x(), p.y(), p.z(), v);
  return to_vec3(v);
}
Vec3 Simulator::ee_ang_vel() const { return to_vec3(dBodyGetAngularVel(bodies_[kNumJoints])); }

Capsule_world Simulator::link_capsule(int link) const {
  const Link& l = model_.links.at(link);
  const Mat3 r = to_mat3(dBodyGetRotation(bodies_.at(link)));
  const Vec3 o = link_frame_pos(link);
  return {o + r * l.capsule.p0, o + r * l.capsule.p1, l.capsule.radius};
}

Vec3 Simulator::linear_momentum() const {
  Vec3 p = Vec3::Zero();
  for (int i = 0; i < model_.num_links(); ++i) p += model_.links[i].mass * to_vec3(dBodyGetLinearVel(bodies_[i]));
  return p;
}

Vec3 Simulator::angular_momentum() const {
  Vec3 h = Vec3::Zero();
  for (int i = 0; i < model_.num_links(); ++i) {
    const Mat3 r = to_mat3(dBodyGetRotation(bodies_[i]));
    const Vec3 w = to_vec3(dBodyGetAngularVel(bodies_[i]));
    const Vec3 v = to_vec3(dBodyGetLinearVel(bodies_[i]));
    h += r * model_.links[i].inertia * r.transpose() * w + link_com(i).cross(model_.links[i].mass * v);
  }
  return h;
}

double Simulator::kinetic_energy() const {
  double e = 0.0;
  for (int i = 0; i < model_.num_links(); ++i) {
    const Mat3 r = to_mat3(dBodyGetRotation(bodies_[i]));
    const Vec3 w = to_vec3(dBodyGetAngularVel(bodies_[i]));
    const Vec3 v = to_vec3(dBodyGetLinearVel(bodies_[i]));
    e += 0.5 * model_.links[i].mass * v.squaredNorm() + 0.5 * w.dot(r * model_.links[i].inertia * r.transpose() * w);
  }
  return e;
}

Clearances Simulator::clearances() const {
  Clearances c;
  const int n = model_.num_links();
  std::vector<Capsule_world> caps(n);
  for (int i = 1; i < n; ++i) caps[i] = link_capsule(i);
  const Box& box = model_.links[0].box;
  const Mat3 base_rot = to_mat3(dBodyGetRotation(bodies_[0]));
  const Vec3 box_centre = base_pos() + base_rot * box.centre;

  auto body_to_point = [&](int i, const Vec3& p) {
    if (i == 0) return point_box_distance(p, box_centre, base_rot, box.half_extent);
    return point_segment_distance(p, caps[i].p0, caps[i].p1) - caps[i].radius;
  };
  c.self_min = INFINITY;
  for (const auto& [a, b] : self_pair_list()) {
    const double d = a == 0
        ? segment_box_distance(caps[b].p0, caps[b].p1, box_centre, base_rot, box.half_extent) - caps[b].radius
        : segment_segment_distance(caps[a].p0, caps[a].p1, caps[b].p0, caps[b].p1) - caps[a].radius - caps[b].radius;
    c.self_pairs.push_back(d);
    if (d < c.self_min) { c.self_min = d; c.self_pair_a = a; c.self_pair_b = b; }
  }
  c.obstacle_min = INFINITY;
  c.target_min = INFINITY;
  for (int i = 0; i < n; ++i) {
    const double dob = body_to_point(i, scenario_.obstacle_pos) - scenario_.obstacle_radius;
    const double dt = body_to_point(i, target_pos_) - scenario_.target_radius;
    c.obstacle_per_link.push_back(dob);
    c.target_per_link.push_back(dt);
    if (dob < c.obstacle_min) { c.obstacle_min = dob; c.obstacle_link = i; }
    if (i != kNumJoints && dt < c.target_min) { c.target_min = dt; c.target_link = i; }
  }
  return c;
}

}  // namespace ffm
