// Independent high-order reference of the ffm free-floating arm, used to check the ODE simulator.
//
// Two separate computations of the same robot live here, on purpose, so that each checks the other:
//   1. Dynamics (step): Featherstone spatial vector algebra in link coordinates. The composite-rigid-body
//      algorithm gives the 12x12 mass matrix, the recursive Newton-Euler algorithm the bias forces, and
//      classical RK4 integrates them. Nothing here is world-frame or momentum based.
//   2. Momentum kinematics (generalized_jacobian, base_velocity_from_joint_rates): the paper's Eqs. 5-9,
//      built in the world frame from per-link centre-of-mass Jacobians and momentum sums. It never
//      touches the spatial-algebra code path.
//
// Frames: W is the inertial world frame. Link i's frame is the URDF link frame (links[0] is the base);
// joint i moves links[i + 1]; the child frame relative to its parent is T(origin_xyz, origin_rot) *
// Rot(axis, q_i), so every joint axis passes through its child frame's origin.
// Zero gravity, no contacts, no joint friction: the only external inputs are the joint torques.
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "robot_model.hpp"

namespace ffm {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat12 = Eigen::Matrix<double, 12, 12>;

// The user-facing state. Every vector is in the world frame W.
struct ReferenceState {
  Vec3 base_position = Vec3::Zero();            // base link frame origin, in W, m
  Quat base_orientation = Quat::Identity();     // rotation W <- base (maps base coordinates into W)
  Vec3 base_linear_velocity = Vec3::Zero();     // velocity of the base link frame origin, in W, m/s
  Vec3 base_angular_velocity = Vec3::Zero();    // base angular velocity, in W, rad/s
  Vec6 q = Vec6::Zero();                        // joint angles, rad (URDF sign convention)
  Vec6 qd = Vec6::Zero();                       // joint rates, rad/s
};

// A rigid transform W <- link: x_W = position + rotation * x_link.
struct FramePose {
  Vec3 position = Vec3::Zero();     // link frame origin, in W
  Mat3 rotation = Mat3::Identity(); // W <- link
};

class ReferenceDynamics {
 public:
  explicit ReferenceDynamics(const RobotModel& model);

  void set_state(const ReferenceState& state);
  ReferenceState state() const;

  // One classical RK4 step of the full floating-base dynamics with the joint torques tau (Nm) held
  // constant over dt (s). tau is applied as given: bounds are the caller's business. dt may be negative
  // (integrates backwards; the tests use that for central differences). Deterministic.
  void step(const Vec6& tau, double dt);

  // ---- kinematics at the current state (all in W) ----
  int num_links() const { return static_cast<int>(model_.links.size()); }
  FramePose link_pose(int link) const;          // W <- link frame
  Vec3 link_com_position(int link) const;       // link centre of mass, in W
  Vec3 tcp_position() const;
  Quat tcp_orientation() const;                 // W <- TCP, (w, x, y, z) with w >= 0
  Vec3 tcp_linear_velocity() const;             // velocity of the TCP point, in W
  Vec3 tcp_angular_velocity() const;            // in W

  // ---- momentum and energy of the whole system (spatial-algebra path) ----
  Vec3 linear_momentum() const;                 // in W, kg m/s
  Vec3 angular_momentum() const;                // about the world origin, in W, kg m^2/s
  double kinetic_energy() const;                // J

  // ---- momentum kinematics of the paper (world-frame path, independent of step()) ----
  // J_g of Eq. 9: maps qd to the TCP twist [v_e; w_e] (in W) under zero total momentum.
  Mat6 generalized_jacobian() const;
  // The base twist [v0; w0] (in W; v0 is the velocity of the base frame origin) that keeps the total
  // momentum zero for the joint rates qd at the current configuration (Eq. 8 solved for x_b dot).
  Vec6 base_velocity_from_joint_rates(const Vec6& qd) const;
  // [P; L] = M_b [v0; w0] + M_m qd (Eq. 8) at the current configuration, P in W, L about the world origin.
  // Returned as the 6x12 matrix [M_b M_m].
  Eigen::Matrix<double, 6, 12> momentum_matrix() const;

  // ---- joint-space inertias at the current configuration, for the reachability analysis ----
  // Free-floating "generalized inertia": the Schur complement H_mm - H_bm^T H_bb^-1 H_bm, i.e. the
  // inertia the joints feel when the base is free and the momentum is zero (T = 1/2 qd^T H* qd).
  Mat6 free_floating_joint_inertia() const;
  // Fixed-base arm: the joint block H_mm of the mass matrix (base held still).
  Mat6 fixed_base_joint_inertia() const;
  // The full 12x12 mass matrix from the composite-rigid-body algorithm, generalized velocity ordered
  // [base angular velocity; base origin velocity; qd] with the base parts in BASE coordinates
  // (Featherstone's convention). Exposed for tests.
  Mat12 mass_matrix() const;

 private:
  // What the integrator integrates. The base twist is kept in base coordinates: then its time derivative
  // is exactly the base spatial acceleration the dynamics returns (no frame-rotation terms).
  struct IntegrationState {
    Vec3 base_position = Vec3::Zero();      // in W
    Eigen::Vector4d base_quat = Eigen::Vector4d(0, 0, 0, 1);  // W <- base, Eigen coeffs order (x, y, z, w)
    Vec6 base_twist = Vec6::Zero();         // [omega; v] of the base, in base coordinates
    Vec6 q = Vec6::Zero();
    Vec6 qd = Vec6::Zero();
  };
  // Per-link quantities at one state, from one forward pass.
  struct Kinematics {
    std::vector<Mat6> parent_to_link;       // Plücker motion transform link <- parent (index 0 unused)
    std::vector<FramePose> pose;            // W <- link
    std::vector<Vec6> twist;                // link spatial velocity [omega; v_origin], in link coordinates
  };

  Kinematics compute_kinematics(const IntegrationState& s) const;
  IntegrationState derivative(const IntegrationState& s, const Vec6& tau) const;
  Mat12 mass_matrix_crba(const Kinematics& k) const;
  Eigen::Matrix<double, 12, 1> bias_forces_rnea(const Kinematics& k, const IntegrationState& s) const;
  // Per-link world-frame CoM Jacobians with respect to u = [v0; w0; qd] (v0, w0 in W).
  void link_com_jacobians(std::vector<Eigen::Matrix<double, 3, 12>>* linear,
                          std::vector<Eigen::Matrix<double, 3, 12>>* angular) const;
  Eigen::Matrix<double, 6, 12> tcp_jacobian_world() const;  // [v_e; w_e] w.r.t. u = [v0; w0; qd]

  RobotModel model_;
  std::vector<Mat6> link_inertia_;          // spatial inertia of each link about its frame origin, link coords
  IntegrationState state_;
  Kinematics kin_;                          // kinematics of state_, refreshed whenever state_ changes
};

// The torque profile of the checks: 80 % of the SPEC 4 bounds (6, 6, 6, 3, 3, 3 Nm), one sinusoid per
// joint, tau_j(t) = 0.8 bound_j sin(2 pi f_j t) with f = (0.23, 0.31, 0.37, 0.43, 0.53, 0.61) Hz. Sample it
// at t_k = 0.025 k and hold it for the control step. Shared here so the ODE convergence study uses the
// very same profile.
Vec6 reference_sinusoidal_torque(double t);

}  // namespace ffm
