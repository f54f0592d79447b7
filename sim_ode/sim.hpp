// The free-floating simulator: ODE (double precision) integrating the URDF robot under joint torques,
// with a kinematic target and obstacle and a sensor model. World frame: inertial, z up, origin at the
// base's initial centre of mass. No gravity, no contact dynamics: collisions are measured as geometric
// clearances (capsules, box, spheres) and judged by the reward and the metrics, not simulated.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "robot_model.hpp"

struct dxWorld;
struct dxBody;
struct dxJoint;
struct dxThreadingImplementation;

namespace ffm {

using Joints = std::array<double, kNumJoints>;

struct Scenario {
  Joints initial_joint_pos{};             // rad; the arm is straight up at zero
  Vec3 target_pos{0.8, 0.0, 1.6};         // m, world
  Quat target_quat{0.707, 0.0, 0.707, 0.0};  // normalized on use
  Vec3 target_lin_vel = Vec3::Zero();     // m/s, world (a drifting target)
  Vec3 target_ang_vel = Vec3::Zero();     // rad/s, world (a tumbling target)
  Vec3 obstacle_pos{1.5, 0.0, 1.0};       // m, world
  double target_radius = 0.1;             // m
  double obstacle_radius = 0.1;           // m
};

struct SensorConfig {
  bool noise_on = false;
  double noise_amplitude = 0.1;           // R ~ U[-a, a], Signal_out = Signal_in * (1 + R) (paper case 3)
  bool ee_relative = true;                // noise on EE-relative vectors: shrinks as the EE closes in
};

struct SimConfig {
  double control_dt = 0.025;              // s, torques held constant over a control step
  double max_substep = 2.5e-5;            // s, dWorldStep size bound, chosen by the convergence study (docs/physics.md)
  SensorConfig sensor;
};

// The target moves kinematically at a constant world-frame twist; its pose at time t (exact).
Vec3 target_pos_at(const Scenario& s, double t);
Quat target_quat_at(const Scenario& s, double t);

// The base's collision box at the start of an episode (the base frame is the world frame then): the
// URDF's 0.75 m cube at the origin. Simulator::reset checks against the loaded model's own box.
Box default_base_box();
// Validation throws std::invalid_argument naming the field and the bad value: non-finite or absurd
// numbers (positions beyond 100 m, target drift beyond 1 m/s or tumbling beyond 2 pi rad/s, radii
// outside (0, 10) m), a target or obstacle sphere overlapping the base box, a target sphere overlapping
// the obstacle sphere.
void validate(const Scenario& s, const Box& base = default_base_box());
void validate(const SimConfig& c);

struct Clearances {                       // m; negative means penetration
  double self_min = 0.0;                  // over non-adjacent link pairs (base box included)
  int self_pair_a = -1, self_pair_b = -1; // link indices of the closest non-adjacent pair
  double obstacle_min = 0.0;              // any body against the obstacle sphere
  int obstacle_link = -1;
  double target_min = 0.0;                // any body except link 6 (which grasps) against the target sphere
  int target_link = -1;
  std::vector<double> self_pairs;         // per non-adjacent pair, in self_pair_list() order
  std::vector<double> obstacle_per_link;  // per body 0..6
  std::vector<double> target_per_link;    // per body 0..6
};

struct Capsule_world { Vec3 p0, p1; double radius; };

class Simulator {
 public:
  Simulator(const RobotModel& model, const SimConfig& config);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  // Puts the robot at rest (zero momentum) in the scenario's configuration; seed drives the sensor noise.
  void reset(const Scenario& scenario, uint64_t seed);
  // Clamps torque to the URDF effort limits, holds it over control_dt, integrates with substeps.
  // Non-finite torque components are replaced by zero (and counted) so a bad command cannot poison ODE.
  void step(const Joints& torque) { step_delayed(torque, 0.0); }
  // The same, with the command taking effect delay_s into the step (rounded to whole substeps): until then
  // the torque applied over the previous step stays on, as a plant sees a command that left the computer
  // delay_s after the state it answers was sampled. 0 <= delay_s < control_dt; delay 0 is step() exactly.
  void step_delayed(const Joints& torque, double delay_s);

  const RobotModel& model() const { return model_; }
  const SimConfig& config() const { return config_; }
  const Scenario& scenario() const { return scenario_; }
  int substeps_per_step() const { return substeps_; }
  double substep() const { return config_.control_dt / substeps_; }
  double time() const { return time_; }
  int64_t steps() const { return steps_; }
  int64_t nonfinite_torques() const { return nonfinite_torques_; }
  const Joints& applied_torque() const { return applied_; }

  // Truth, world frame.
  Vec3 base_pos() const;                  // base link frame origin (= its CoM)
  Quat base_quat() const;
  Vec3 base_lin_vel() const;
  Vec3 base_ang_vel() const;
  Joints joint_pos() const;               // rad, continuous (unwrapped), URDF sign convention
  Joints joint_vel() const;
  Vec3 ee_pos() const;                    // tool centre point
  Quat ee_quat() const;
  Vec3 ee_lin_vel() const;
  Vec3 ee_ang_vel() const;
  Vec3 target_pos() const { return target_pos_; }
  Quat target_quat() const { return target_quat_; }
  Vec3 obstacle_pos() const { return scenario_.obstacle_pos; }
  Vec3 link_frame_pos(int link) const;
  Quat link_frame_quat(int link) const;
  Vec3 link_com(int link) const;
  Capsule_world link_capsule(int link) const;  // link >= 1
  Vec3 linear_momentum() const;           // kg m/s
  Vec3 angular_momentum() const;          // kg m^2/s, about the world origin
  double kinetic_energy() const;
  Clearances clearances() const;
  // ffm::self_collision_pairs() (robot_model.hpp): the pairs Clearances::self_pairs is measured over, in order.
  static const SelfPairs& self_pair_list() { return self_collision_pairs(); }

  // Sensor model output of the latest step (drawn once per step, so repeated reads agree).
  Vec3 measured_target_pos() const { return meas_target_pos_; }
  Quat measured_target_quat() const { return meas_target_quat_; }
  Vec3 measured_obstacle_pos() const { return meas_obstacle_pos_; }

 private:
  void build_bodies(const Joints& q0);
  void destroy_world();
  void update_joint_unwrap();
  void sample_sensor();
  double uniform_pm1();                   // U[-1, 1] from the seeded generator

  RobotModel model_;
  SimConfig config_;
  Scenario scenario_;
  int substeps_ = 0;
  dxWorld* world_ = nullptr;
  dxThreadingImplementation* threading_ = nullptr;  // per simulator: ODE's default one is shared and not thread-safe
  std::vector<dxBody*> bodies_;           // one per link, at the link CoM, axes along the link frame
  std::vector<dxJoint*> hinges_;          // hinge i: body1 = child link i+1, body2 = parent link i
  Joints q0_{};
  Joints hinge_raw_prev_{};
  Joints hinge_turns_{};                  // unwrapped angle = q0 + raw + turns
  Joints applied_{};
  double time_ = 0.0;
  int64_t steps_ = 0;
  int64_t nonfinite_torques_ = 0;
  Vec3 target_pos_ = Vec3::Zero();
  Quat target_quat_ = Quat::Identity();
  Vec3 meas_target_pos_ = Vec3::Zero();
  Quat meas_target_quat_ = Quat::Identity();
  Vec3 meas_obstacle_pos_ = Vec3::Zero();
  std::array<uint64_t, 4> rng_{};
};

}  // namespace ffm
