// The robot model as the URDF describes it: a free base and a serial chain of revolute joints.
// Parsed once from sim_ode/robot/ffm_arm.urdf; the ODE simulator and the reference dynamics both build
// from this struct, so they simulate the same robot by construction.
#pragma once
#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace ffm {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

constexpr int kNumJoints = 6;
constexpr int kNumBodies = kNumJoints + 1;  // body 0 the base, bodies 1..6 the links

// The self-collision pairs, their one definition: every pair of bodies (a, b) with b >= a + 2 (adjacent
// bodies share a joint and always touch), in the order a = 0..6, b = a + 2..6; pair (0, b) is the base's box
// against link b's capsule. The simulator's clearances and verdict measure these (Simulator::clearances);
// ffm-robot-model-gen writes them into the flight runtime's generated model (runtime/baselines), and the
// C ABI hands them out (ffsim_self_pair), for Python's ffm.sim.self_pairs(). Nothing else states the rule.
template <class F>
constexpr void for_each_self_pair(F&& visit) {
  for (int a = 0; a < kNumBodies; ++a)
    for (int b = a + 2; b < kNumBodies; ++b) visit(a, b);
}

constexpr int count_self_pairs() {
  int n = 0;
  for_each_self_pair([&n](int, int) { ++n; });
  return n;
}

constexpr int kNumSelfPairs = count_self_pairs();
using SelfPairs = std::array<std::array<int, 2>, kNumSelfPairs>;

constexpr SelfPairs make_self_pairs() {
  SelfPairs pairs{};
  int k = 0;
  for_each_self_pair([&pairs, &k](int a, int b) {
    pairs[k][0] = a;
    pairs[k][1] = b;
    ++k;
  });
  return pairs;
}

inline constexpr SelfPairs kSelfCollisionPairs = make_self_pairs();
constexpr const SelfPairs& self_collision_pairs() { return kSelfCollisionPairs; }

struct Capsule {            // segment from p0 to p1 (link frame) swept by a sphere of radius
  Vec3 p0 = Vec3::Zero();
  Vec3 p1 = Vec3::Zero();
  double radius = 0.0;
};

struct Box {                // box centred at centre (link frame), axes along the link frame
  Vec3 centre = Vec3::Zero();
  Vec3 half_extent = Vec3::Zero();
};

struct Link {
  std::string name;
  double mass = 0.0;        // kg
  Vec3 com = Vec3::Zero();  // centre of mass in the link frame, m
  Mat3 inertia = Mat3::Zero();  // about the CoM, expressed in the link frame, kg m^2
  bool has_capsule = false;
  Capsule capsule;
  bool has_box = false;
  Box box;
};

struct Joint {              // revolute joint i connects links[i] (parent) to links[i+1] (child)
  std::string name;
  Vec3 origin_xyz = Vec3::Zero();   // child link frame origin in the parent link frame at q = 0
  Mat3 origin_rot = Mat3::Identity();  // child link frame orientation in the parent frame at q = 0
  Vec3 axis = Vec3::UnitZ();        // unit, in the child (= joint) frame
  double effort_limit = 0.0;        // Nm, |u| <= effort_limit
};

struct RobotModel {
  std::vector<Link> links;          // links[0] is the free base, links[1..6] the arm
  std::vector<Joint> joints;        // joints[i] moves links[i + 1]
  std::string tcp_parent;           // link carrying the tool centre point (link6)
  Vec3 tcp_xyz = Vec3::Zero();      // TCP frame origin in the tcp_parent frame
  Mat3 tcp_rot = Mat3::Identity();  // TCP frame orientation in the tcp_parent frame

  int num_links() const { return static_cast<int>(links.size()); }
  double total_mass() const;
};

// Parses a URDF file. Throws std::runtime_error naming the file, the element and what is wrong
// (missing link, non-positive mass, inertia not positive definite, unsupported joint type, ...).
RobotModel load_urdf(const std::string& path);

// Rotation from URDF roll-pitch-yaw (fixed axes x, then y, then z).
Mat3 rpy_to_matrix(const Vec3& rpy);

}  // namespace ffm
