// Reference dynamics of the ffm free-floating arm. See reference_dynamics.hpp for the two independent
// code paths. Spatial vectors follow Featherstone (Rigid Body Dynamics Algorithms, 2008): motion vectors
// are [omega; v] with v the velocity of the point at the frame origin, force vectors are [n; f] with n the
// moment about the frame origin, both expressed in the named frame's coordinates.
#include "reference_dynamics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ffm {

namespace {

using Mat3x12 = Eigen::Matrix<double, 3, 12>;
using Vec12 = Eigen::Matrix<double, 12, 1>;

Mat3 skew(const Vec3& a) {
  Mat3 s;
  s << 0, -a.z(), a.y(),
       a.z(), 0, -a.x(),
       -a.y(), a.x(), 0;
  return s;
}

// Plücker motion transform B <- A, for a frame B whose origin sits at r (in A coordinates) and whose
// orientation is rotation_a_from_b (maps B coordinates into A). Force vectors transform A <- B with
// the transpose of the returned matrix.
Mat6 motion_transform(const Mat3& rotation_a_from_b, const Vec3& r) {
  const Mat3 e = rotation_a_from_b.transpose();  // B <- A
  Mat6 x = Mat6::Zero();
  x.topLeftCorner<3, 3>() = e;
  x.bottomLeftCorner<3, 3>() = -e * skew(r);
  x.bottomRightCorner<3, 3>() = e;
  return x;
}

// Spatial cross product for motion vectors, v x m.
Mat6 motion_cross(const Vec6& v) {
  Mat6 c = Mat6::Zero();
  c.topLeftCorner<3, 3>() = skew(v.head<3>());
  c.bottomLeftCorner<3, 3>() = skew(v.tail<3>());
  c.bottomRightCorner<3, 3>() = skew(v.head<3>());
  return c;
}

// Spatial cross product for force vectors, v x* f = -(v x)^T f.
Mat6 force_cross(const Vec6& v) { return -motion_cross(v).transpose(); }

// Spatial inertia about the link frame origin, in link coordinates, of a body with mass m, centre of
// mass c and rotational inertia inertia_com about the centre of mass (both in link coordinates).
Mat6 spatial_inertia(double m, const Vec3& c, const Mat3& inertia_com) {
  const Mat3 cx = skew(c);
  Mat6 i;
  i.topLeftCorner<3, 3>() = inertia_com + m * cx * cx.transpose();
  i.topRightCorner<3, 3>() = m * cx;
  i.bottomLeftCorner<3, 3>() = m * cx.transpose();
  i.bottomRightCorner<3, 3>() = m * Mat3::Identity();
  return i;
}

// Motion subspace of a revolute joint about a unit axis through the child frame origin, child coords.
Vec6 revolute_subspace(const Vec3& axis) {
  Vec6 s = Vec6::Zero();
  s.head<3>() = axis;
  return s;
}

Mat3 joint_rotation(const Joint& j, double q) {  // parent <- child at joint angle q
  return j.origin_rot * Eigen::AngleAxisd(q, j.axis).toRotationMatrix();
}

Quat quat_from_coeffs(const Eigen::Vector4d& xyzw) { return Quat(xyzw(3), xyzw(0), xyzw(1), xyzw(2)); }

Mat3 rotation_from_coeffs(const Eigen::Vector4d& xyzw) {
  // RK4 stages carry a slightly non-unit quaternion; the rotation is that of its direction.
  return quat_from_coeffs(xyzw).normalized().toRotationMatrix();
}

}  // namespace

ReferenceDynamics::ReferenceDynamics(const RobotModel& model) : model_(model) {
  if (model_.num_links() != kNumJoints + 1 || static_cast<int>(model_.joints.size()) != kNumJoints) {
    throw std::invalid_argument("ReferenceDynamics: expected a base and " + std::to_string(kNumJoints) +
                                " jointed links, got " + std::to_string(model_.num_links()) + " links");
  }
  for (const Link& l : model_.links) link_inertia_.push_back(spatial_inertia(l.mass, l.com, l.inertia));
  kin_ = compute_kinematics(state_);
}

void ReferenceDynamics::set_state(const ReferenceState& s) {
  const Quat q_wb = s.base_orientation.normalized();
  const Mat3 r_wb = q_wb.toRotationMatrix();
  state_.base_position = s.base_position;
  state_.base_quat = q_wb.coeffs();
  state_.base_twist.head<3>() = r_wb.transpose() * s.base_angular_velocity;  // W -> base coordinates
  state_.base_twist.tail<3>() = r_wb.transpose() * s.base_linear_velocity;
  state_.q = s.q;
  state_.qd = s.qd;
  kin_ = compute_kinematics(state_);
}

ReferenceState ReferenceDynamics::state() const {
  ReferenceState s;
  const Mat3 r_wb = rotation_from_coeffs(state_.base_quat);
  s.base_position = state_.base_position;
  s.base_orientation = quat_from_coeffs(state_.base_quat).normalized();
  s.base_angular_velocity = r_wb * state_.base_twist.head<3>();
  s.base_linear_velocity = r_wb * state_.base_twist.tail<3>();
  s.q = state_.q;
  s.qd = state_.qd;
  return s;
}

ReferenceDynamics::Kinematics ReferenceDynamics::compute_kinematics(const IntegrationState& s) const {
  const int n = num_links();
  Kinematics k;
  k.parent_to_link.assign(n, Mat6::Identity());
  k.pose.resize(n);
  k.twist.resize(n);
  k.pose[0].position = s.base_position;
  k.pose[0].rotation = rotation_from_coeffs(s.base_quat);
  k.twist[0] = s.base_twist;
  for (int i = 1; i < n; ++i) {
    const Joint& j = model_.joints[i - 1];
    const Mat3 r_parent_child = joint_rotation(j, s.q(i - 1));
    k.parent_to_link[i] = motion_transform(r_parent_child, j.origin_xyz);
    k.pose[i].rotation = k.pose[i - 1].rotation * r_parent_child;
    k.pose[i].position = k.pose[i - 1].position + k.pose[i - 1].rotation * j.origin_xyz;
    k.twist[i] = k.parent_to_link[i] * k.twist[i - 1] + revolute_subspace(j.axis) * s.qd(i - 1);
  }
  return k;
}

// Composite-rigid-body algorithm (Featherstone 6.2, floating base). Generalized velocity ordering:
// [base twist in base coordinates (6); qd (6)].
Mat12 ReferenceDynamics::mass_matrix_crba(const Kinematics& k) const {
  const int n = num_links();
  std::vector<Mat6> composite = link_inertia_;  // inertia of link i and everything outboard, link i coords
  for (int i = n - 1; i >= 1; --i) {
    const Mat6& x = k.parent_to_link[i];
    composite[i - 1] += x.transpose() * composite[i] * x;
  }
  Mat12 h = Mat12::Zero();
  h.topLeftCorner<6, 6>() = composite[0];
  for (int i = 1; i < n; ++i) {
    const int col = 6 + (i - 1);
    Vec6 f = composite[i] * revolute_subspace(model_.joints[i - 1].axis);  // force to move joint i alone
    h(col, col) = revolute_subspace(model_.joints[i - 1].axis).dot(f);
    int body = i;
    while (body > 1) {  // carry the force inboard, joint by joint
      f = k.parent_to_link[body].transpose() * f;
      --body;
      const int row = 6 + (body - 1);
      h(row, col) = revolute_subspace(model_.joints[body - 1].axis).dot(f);
      h(col, row) = h(row, col);
    }
    f = k.parent_to_link[1].transpose() * f;  // into base coordinates
    h.block<6, 1>(0, col) = f;
    h.block<1, 6>(col, 0) = f.transpose();
  }
  return h;
}

// Recursive Newton-Euler with zero base and joint accelerations: the velocity-product (Coriolis,
// centrifugal, gyroscopic) generalized forces C such that H nu_dot + C = [0; tau].
Vec12 ReferenceDynamics::bias_forces_rnea(const Kinematics& k, const IntegrationState& s) const {
  const int n = num_links();
  std::vector<Vec6> accel(n, Vec6::Zero());  // spatial acceleration with nu_dot = 0, link coordinates
  std::vector<Vec6> force(n);                // net force link i's inboard joint transmits, link coords
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      const Vec6 s_i = revolute_subspace(model_.joints[i - 1].axis);
      accel[i] = k.parent_to_link[i] * accel[i - 1] + motion_cross(k.twist[i]) * s_i * s.qd(i - 1);
    }
    force[i] = link_inertia_[i] * accel[i] + force_cross(k.twist[i]) * (link_inertia_[i] * k.twist[i]);
  }
  Vec12 c = Vec12::Zero();
  for (int i = n - 1; i >= 1; --i) {
    c(6 + (i - 1)) = revolute_subspace(model_.joints[i - 1].axis).dot(force[i]);
    force[i - 1] += k.parent_to_link[i].transpose() * force[i];
  }
  c.head<6>() = force[0];
  return c;
}

ReferenceDynamics::IntegrationState ReferenceDynamics::derivative(const IntegrationState& s,
                                                                  const Vec6& tau) const {
  const Kinematics k = compute_kinematics(s);
  const Mat12 h = mass_matrix_crba(k);
  Vec12 generalized_force = Vec12::Zero();  // no force on the free base, tau on the joints
  generalized_force.tail<6>() = tau;
  const Vec12 nu_dot = h.ldlt().solve(generalized_force - bias_forces_rnea(k, s));

  IntegrationState d;
  const Vec3 omega_base = s.base_twist.head<3>();  // base coordinates
  d.base_position = k.pose[0].rotation * s.base_twist.tail<3>();  // origin velocity, into W
  // q_dot = 1/2 q (x) (0, omega_body): the body-frame angular velocity multiplies from the right.
  const Quat q = quat_from_coeffs(s.base_quat);
  const Quat omega_quat(0.0, omega_base.x(), omega_base.y(), omega_base.z());
  d.base_quat = 0.5 * (q * omega_quat).coeffs();
  // In base coordinates d/dt(twist) is exactly the spatial acceleration (v x v = 0).
  d.base_twist = nu_dot.head<6>();
  d.q = s.qd;
  d.qd = nu_dot.tail<6>();
  return d;
}

void ReferenceDynamics::step(const Vec6& tau, double dt) {
  auto advanced = [](const IntegrationState& s, const IntegrationState& d, double h) {
    IntegrationState out;
    out.base_position = s.base_position + h * d.base_position;
    out.base_quat = s.base_quat + h * d.base_quat;
    out.base_twist = s.base_twist + h * d.base_twist;
    out.q = s.q + h * d.q;
    out.qd = s.qd + h * d.qd;
    return out;
  };
  const IntegrationState& s0 = state_;
  const IntegrationState k1 = derivative(s0, tau);
  const IntegrationState k2 = derivative(advanced(s0, k1, 0.5 * dt), tau);
  const IntegrationState k3 = derivative(advanced(s0, k2, 0.5 * dt), tau);
  const IntegrationState k4 = derivative(advanced(s0, k3, dt), tau);
  IntegrationState next = s0;
  next = advanced(next, k1, dt / 6.0);
  next = advanced(next, k2, dt / 3.0);
  next = advanced(next, k3, dt / 3.0);
  next = advanced(next, k4, dt / 6.0);
  // The quaternion ODE preserves the norm only exactly; RK4 drifts it by O(dt^5) per step.
  next.base_quat.normalize();
  state_ = next;
  kin_ = compute_kinematics(state_);
}

// ---------------------------------------------------------------- kinematics queries

FramePose ReferenceDynamics::link_pose(int link) const {
  if (link < 0 || link >= num_links()) throw std::out_of_range("link_pose: no link " + std::to_string(link));
  return kin_.pose[link];
}

Vec3 ReferenceDynamics::link_com_position(int link) const {
  const FramePose p = link_pose(link);
  return p.position + p.rotation * model_.links[link].com;
}

Vec3 ReferenceDynamics::tcp_position() const {
  const FramePose& p = kin_.pose.back();
  return p.position + p.rotation * model_.tcp_xyz;
}

Quat ReferenceDynamics::tcp_orientation() const {
  Quat q(kin_.pose.back().rotation * model_.tcp_rot);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() *= -1.0;  // one of the two equivalent signs, fixed for comparisons
  return q;
}

Vec3 ReferenceDynamics::tcp_linear_velocity() const {
  const Vec6& v = kin_.twist.back();  // last link, its coordinates
  return kin_.pose.back().rotation * (v.tail<3>() + v.head<3>().cross(model_.tcp_xyz));
}

Vec3 ReferenceDynamics::tcp_angular_velocity() const {
  return kin_.pose.back().rotation * kin_.twist.back().head<3>();
}

Vec3 ReferenceDynamics::linear_momentum() const {
  Vec3 p = Vec3::Zero();
  for (int i = 0; i < num_links(); ++i) {
    const Vec6 h = link_inertia_[i] * kin_.twist[i];  // [moment about link origin; linear], link coords
    p += kin_.pose[i].rotation * h.tail<3>();
  }
  return p;
}

Vec3 ReferenceDynamics::angular_momentum() const {
  Vec3 l = Vec3::Zero();
  for (int i = 0; i < num_links(); ++i) {
    const Vec6 h = link_inertia_[i] * kin_.twist[i];
    const FramePose& pose = kin_.pose[i];
    // shift the moment from the link origin to the world origin
    l += pose.rotation * h.head<3>() + pose.position.cross(pose.rotation * h.tail<3>());
  }
  return l;
}

double ReferenceDynamics::kinetic_energy() const {
  double t = 0.0;
  for (int i = 0; i < num_links(); ++i) t += 0.5 * kin_.twist[i].dot(link_inertia_[i] * kin_.twist[i]);
  return t;
}

// ---------------------------------------------------------------- joint-space inertias

Mat12 ReferenceDynamics::mass_matrix() const { return mass_matrix_crba(kin_); }

Mat6 ReferenceDynamics::free_floating_joint_inertia() const {
  const Mat12 h = mass_matrix();
  const Mat6 h_bb = h.topLeftCorner<6, 6>();
  const Mat6 h_bm = h.topRightCorner<6, 6>();
  const Mat6 schur = h.bottomRightCorner<6, 6>() - h_bm.transpose() * h_bb.ldlt().solve(h_bm);
  return 0.5 * (schur + schur.transpose());  // symmetric by construction; remove round-off asymmetry
}

Mat6 ReferenceDynamics::fixed_base_joint_inertia() const { return mass_matrix().bottomRightCorner<6, 6>(); }

// ---------------------------------------------------------------- momentum kinematics (paper Eqs. 5-9)
// Everything below is in W and uses u = [v0; w0; qd], v0 the base-origin velocity. It only uses the
// link poses (forward kinematics), not the spatial-algebra velocities, inertias or dynamics.

void ReferenceDynamics::link_com_jacobians(std::vector<Mat3x12>* linear, std::vector<Mat3x12>* angular) const {
  const int n = num_links();
  const Vec3 base_origin = kin_.pose[0].position;
  linear->assign(n, Mat3x12::Zero());
  angular->assign(n, Mat3x12::Zero());
  for (int i = 0; i < n; ++i) {
    const Vec3 com = link_com_position(i);
    // base translation and rotation move every link rigidly
    (*linear)[i].block<3, 3>(0, 0) = Mat3::Identity();
    (*linear)[i].block<3, 3>(0, 3) = -skew(com - base_origin);  // w0 x (r_i - r_0)
    (*angular)[i].block<3, 3>(0, 3) = Mat3::Identity();
    // joint j (moving links[j + 1]) moves link i if j + 1 <= i; its axis passes through links[j + 1]'s origin
    for (int j = 0; j + 1 <= i; ++j) {
      const Vec3 axis_w = kin_.pose[j + 1].rotation * model_.joints[j].axis;
      const Vec3 joint_point = kin_.pose[j + 1].position;
      (*linear)[i].col(6 + j) = axis_w.cross(com - joint_point);
      (*angular)[i].col(6 + j) = axis_w;
    }
  }
}

Eigen::Matrix<double, 6, 12> ReferenceDynamics::momentum_matrix() const {
  std::vector<Mat3x12> jv, jw;
  link_com_jacobians(&jv, &jw);
  Eigen::Matrix<double, 6, 12> a = Eigen::Matrix<double, 6, 12>::Zero();
  for (int i = 0; i < num_links(); ++i) {
    const Link& l = model_.links[i];
    const Mat3& r = kin_.pose[i].rotation;
    const Mat3 inertia_world = r * l.inertia * r.transpose();  // about the CoM, in W
    a.topRows<3>() += l.mass * jv[i];                                                   // Eq. 6
    a.bottomRows<3>() += inertia_world * jw[i] + l.mass * skew(link_com_position(i)) * jv[i];  // Eq. 7
  }
  return a;
}

Eigen::Matrix<double, 6, 12> ReferenceDynamics::tcp_jacobian_world() const {
  const Vec3 base_origin = kin_.pose[0].position;
  const Vec3 tcp = tcp_position();
  Eigen::Matrix<double, 6, 12> j = Eigen::Matrix<double, 6, 12>::Zero();
  j.block<3, 3>(0, 0) = Mat3::Identity();  // Eq. 3: v0 + w0 x (p_e - r_0) ...
  j.block<3, 3>(0, 3) = -skew(tcp - base_origin);
  j.block<3, 3>(3, 3) = Mat3::Identity();  // Eq. 4: w0 + ...
  for (int k = 0; k < kNumJoints; ++k) {
    const Vec3 axis_w = kin_.pose[k + 1].rotation * model_.joints[k].axis;
    j.block<3, 1>(0, 6 + k) = axis_w.cross(tcp - kin_.pose[k + 1].position);
    j.block<3, 1>(3, 6 + k) = axis_w;
  }
  return j;
}

Vec6 ReferenceDynamics::base_velocity_from_joint_rates(const Vec6& qd) const {
  const Eigen::Matrix<double, 6, 12> a = momentum_matrix();
  const Mat6 m_b = a.leftCols<6>();
  const Mat6 m_m = a.rightCols<6>();
  // M_b is not symmetric in this [P; L] vs [v0; w0] form, so LU rather than LDLT.
  return -m_b.partialPivLu().solve(m_m * qd);
}

Mat6 ReferenceDynamics::generalized_jacobian() const {
  const Eigen::Matrix<double, 6, 12> a = momentum_matrix();
  const Eigen::Matrix<double, 6, 12> j = tcp_jacobian_world();
  const Mat6 m_b = a.leftCols<6>();
  const Mat6 m_m = a.rightCols<6>();
  return j.rightCols<6>() - j.leftCols<6>() * m_b.partialPivLu().solve(m_m);  // Eq. 9
}

Vec6 reference_sinusoidal_torque(double t) {
  const double bound[kNumJoints] = {6, 6, 6, 3, 3, 3};                      // Nm
  const double freq_hz[kNumJoints] = {0.23, 0.31, 0.37, 0.43, 0.53, 0.61};  // distinct, not harmonics
  Vec6 tau;
  for (int j = 0; j < kNumJoints; ++j) tau(j) = 0.8 * bound[j] * std::sin(2.0 * M_PI * freq_hz[j] * t);
  return tau;
}

}  // namespace ffm
