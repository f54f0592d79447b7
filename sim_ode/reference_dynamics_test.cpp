// Checks of the reference dynamics against physics (conservation laws), against itself (RK4
// self-convergence) and against the independent momentum-kinematics path (generalized Jacobian).
// Usage: reference_dynamics_test <path/to/ffm_arm.urdf> [--timing]
// Exit status 0 when every check passes. Each check prints the measured number and its tolerance.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <string>

#include "reference_dynamics.hpp"
#include "robot_model.hpp"

namespace {

using ffm::Quat;
using ffm::ReferenceDynamics;
using ffm::ReferenceState;
using ffm::Vec3;
using ffm::Vec6;

constexpr double kControlPeriod = 0.025;  // s, torques are sampled and held this long (SPEC 4)
constexpr double kEpisode = 10.0;         // s, 400 control steps

// Counts failures; prints one line per check with the measured value and the bound.
class Checker {
 public:
  void check_below(const char* what, double measured, double bound) {
    const bool ok = std::isfinite(measured) && measured < bound;
    std::printf("[%s] %-66s %.3e  (bound %.1e)\n", ok ? " ok " : "FAIL", what, measured, bound);
    if (!ok) ++failures_;
  }
  int failures() const { return failures_; }

 private:
  int failures_ = 0;
};

struct ProfileResult {
  double max_linear_momentum = 0.0;   // max |P| over the control steps, kg m/s
  double max_angular_momentum = 0.0;  // max |L| about the world origin, kg m^2/s
  double max_energy_change = 0.0;     // max |T - T0|, J
};

// Runs duration seconds: torque(t_k) sampled every control period and held over round(period / dt)
// RK4 substeps. Monitors momentum and energy at every control-step boundary.
template <typename TorqueFn>
ProfileResult run_profile(ReferenceDynamics* dyn, double dt, double duration, TorqueFn torque) {
  const int substeps = static_cast<int>(std::lround(kControlPeriod / dt));
  if (std::abs(substeps * dt - kControlPeriod) > 1e-12) throw std::invalid_argument("dt must divide the control period");
  const int control_steps = static_cast<int>(std::lround(duration / kControlPeriod));
  const double energy0 = dyn->kinetic_energy();
  ProfileResult r;
  for (int k = 0; k < control_steps; ++k) {
    const Vec6 tau = torque(k * kControlPeriod);
    for (int s = 0; s < substeps; ++s) dyn->step(tau, dt);
    r.max_linear_momentum = std::max(r.max_linear_momentum, dyn->linear_momentum().norm());
    r.max_angular_momentum = std::max(r.max_angular_momentum, dyn->angular_momentum().norm());
    r.max_energy_change = std::max(r.max_energy_change, std::abs(dyn->kinetic_energy() - energy0));
  }
  return r;
}

Vec6 zero_torque(double) { return Vec6::Zero(); }

double max_state_difference(const ReferenceState& a, const ReferenceState& b) {
  double d = (a.base_position - b.base_position).cwiseAbs().maxCoeff();
  d = std::max(d, a.base_orientation.angularDistance(b.base_orientation));
  d = std::max(d, (a.base_linear_velocity - b.base_linear_velocity).cwiseAbs().maxCoeff());
  d = std::max(d, (a.base_angular_velocity - b.base_angular_velocity).cwiseAbs().maxCoeff());
  d = std::max(d, (a.q - b.q).cwiseAbs().maxCoeff());
  d = std::max(d, (a.qd - b.qd).cwiseAbs().maxCoeff());
  return d;
}

// A bent, moving configuration away from the symmetric q = 0 pose, with a displaced, rotated base so
// that world-origin terms are exercised. Base velocity set so that the total momentum is zero.
ReferenceState moving_zero_momentum_state(const ReferenceDynamics& model_dyn) {
  ReferenceState s;
  s.base_position = Vec3(0.3, -0.2, 0.1);
  s.base_orientation = Quat(Eigen::AngleAxisd(0.4, Vec3(1, 2, 3).normalized()));
  s.q << 0.3, -0.6, 0.4, 1.1, -0.5, 0.8;
  s.qd << 0.3, -0.2, 0.25, 0.4, -0.3, 0.5;
  ReferenceDynamics dyn = model_dyn;
  dyn.set_state(s);  // configuration first: the momentum matrix depends on it
  const Vec6 base = dyn.base_velocity_from_joint_rates(s.qd);
  s.base_linear_velocity = base.head<3>();
  s.base_angular_velocity = base.tail<3>();
  return s;
}

void check_tcp_at_zero(const ReferenceDynamics& proto, Checker* c) {
  ReferenceDynamics dyn = proto;
  dyn.set_state(ReferenceState{});
  c->check_below("(f) TCP at q=0 minus (0,0,2.675), m", (dyn.tcp_position() - Vec3(0, 0, 2.675)).norm(), 1e-12);
}

void check_rest(const ReferenceDynamics& proto, Checker* c) {
  ReferenceDynamics dyn = proto;
  ReferenceState s;
  s.q << 0.3, -0.6, 0.4, 1.1, -0.5, 0.8;
  dyn.set_state(s);
  run_profile(&dyn, 1e-3, 1.0, zero_torque);
  c->check_below("(a) zero torque from rest: max state change over 1 s", max_state_difference(dyn.state(), s), 1e-15);
}

// Momentum is conserved by the equations but not exactly by RK4 (it is not a linear function of the
// state), so the drift is RK4 truncation error, O(dt^4). Under this profile the wrist reaches ~17 rad/s
// and 1 ms gives ~8e-9 kg m/s; the 1e-9 / 1e-8 targets are checked at 0.5 ms, the 1 ms numbers against
// their own bound, and the 1 ms -> 0.5 ms ratio must show the dt^4 fall (ratio 16) so that a drift that
// does not shrink with the step (a modelling bug) cannot pass.
void check_momentum_under_torque(const ReferenceDynamics& proto, Checker* c) {
  ProfileResult r[2];
  const double dts[2] = {1e-3, 0.5e-3};
  ReferenceState end_state[2];
  for (int i = 0; i < 2; ++i) {
    ReferenceDynamics dyn = proto;
    dyn.set_state(ReferenceState{});
    r[i] = run_profile(&dyn, dts[i], kEpisode, ffm::reference_sinusoidal_torque);
    end_state[i] = dyn.state();
    if (i == 0) {
      std::printf("       end of profile (1 ms): q = [%.3f %.3f %.3f %.3f %.3f %.3f] rad, TCP = (%.4f, %.4f, %.4f) m\n",
                  end_state[0].q(0), end_state[0].q(1), end_state[0].q(2), end_state[0].q(3), end_state[0].q(4),
                  end_state[0].q(5), dyn.tcp_position().x(), dyn.tcp_position().y(), dyn.tcp_position().z());
    }
  }
  c->check_below("(b) 10 s sinusoid, dt 0.5 ms: max |P|, kg m/s", r[1].max_linear_momentum, 1e-9);
  c->check_below("(b) 10 s sinusoid, dt 0.5 ms: max |L| about origin, kg m^2/s", r[1].max_angular_momentum, 1e-8);
  c->check_below("(b) 10 s sinusoid, dt 1 ms: max |P|, kg m/s", r[0].max_linear_momentum, 2e-8);
  c->check_below("(b) 10 s sinusoid, dt 1 ms: max |L| about origin, kg m^2/s", r[0].max_angular_momentum, 5e-8);
  c->check_below("(b) |P| drift ratio 1 ms / 0.5 ms, |log2 - 4|", std::abs(std::log2(r[0].max_linear_momentum / r[1].max_linear_momentum) - 4.0), 0.5);
  c->check_below("(b) |L| drift ratio 1 ms / 0.5 ms, |log2 - 4|", std::abs(std::log2(r[0].max_angular_momentum / r[1].max_angular_momentum) - 4.0), 0.5);

  // Determinism: the same run twice gives the same bits.
  ReferenceDynamics again = proto;
  again.set_state(ReferenceState{});
  run_profile(&again, dts[0], kEpisode, ffm::reference_sinusoidal_torque);
  c->check_below("(b) determinism: same 1 ms run twice, max state difference (must be 0)", max_state_difference(again.state(), end_state[0]), 1e-300);
}

void check_energy(const ReferenceDynamics& proto, Checker* c) {
  ReferenceDynamics dyn = proto;
  dyn.set_state(moving_zero_momentum_state(proto));
  const double energy0 = dyn.kinetic_energy();
  const ProfileResult r = run_profile(&dyn, 1e-3, kEpisode, zero_torque);
  std::printf("       initial kinetic energy %.6f J\n", energy0);
  c->check_below("(c) zero torque, 10 s, dt 1 ms: max |T - T0| / T0", r.max_energy_change / energy0, 1e-10);
  c->check_below("(c) same run: max |P|, kg m/s", r.max_linear_momentum, 1e-9);
  c->check_below("(c) same run: max |L| about origin, kg m^2/s", r.max_angular_momentum, 1e-8);
}

void check_self_convergence(const ReferenceDynamics& proto, Checker* c) {
  // 1 ms and 0.5 ms are the checked pair; 2.5 ms and 1.25 ms (which also divide 25 ms) measure the order.
  const double dts[4] = {2.5e-3, 1.25e-3, 1e-3, 0.5e-3};
  Vec3 tcp[4];
  Vec6 q[4];
  for (int i = 0; i < 4; ++i) {
    ReferenceDynamics dyn = proto;
    dyn.set_state(ReferenceState{});
    run_profile(&dyn, dts[i], kEpisode, ffm::reference_sinusoidal_torque);
    tcp[i] = dyn.tcp_position();
    q[i] = dyn.state().q;
  }
  const double e_coarse = (tcp[0] - tcp[1]).norm();  // 2.5 ms vs 1.25 ms
  const double e_fine = (tcp[1] - tcp[3]).norm();    // 1.25 ms vs 0.5 ms
  // With error ~ C dt^p: e_coarse = C (2.5^p - 1.25^p), e_fine = C (1.25^p - 0.5^p) (dt in ms).
  // For p = 4 the ratio is 228.5 / 2.379 = 96.1; solve for p by bisection on the ratio.
  const double ratio = e_coarse / e_fine;
  double lo = 1.0, hi = 8.0;
  for (int it = 0; it < 60; ++it) {
    const double p = 0.5 * (lo + hi);
    const double model = (std::pow(2.5, p) - std::pow(1.25, p)) / (std::pow(1.25, p) - std::pow(0.5, p));
    (model < ratio ? lo : hi) = p;
  }
  const double order = 0.5 * (lo + hi);
  const double e_checked = (tcp[2] - tcp[3]).norm();
  std::printf("       |TCP(2.5 ms) - TCP(1.25 ms)| = %.3e m, |TCP(1.25 ms) - TCP(0.5 ms)| = %.3e m, observed order %.2f\n",
              e_coarse, e_fine, order);
  std::printf("       max |q(1 ms) - q(0.5 ms)| = %.3e rad\n", (q[2] - q[3]).cwiseAbs().maxCoeff());
  c->check_below("(d) RK4 1 ms vs 0.5 ms after 10 s: TCP position difference, m", e_checked, 1e-4);
  c->check_below("(d) |observed order - 4|", std::abs(order - 4.0), 0.5);
}

void check_generalized_jacobian(const ReferenceDynamics& proto, Checker* c) {
  const ReferenceState s = moving_zero_momentum_state(proto);
  ReferenceDynamics dyn = proto;
  dyn.set_state(s);

  // The two momentum computations (spatial algebra vs world-frame CoM Jacobians) at an arbitrary,
  // non-zero-momentum velocity.
  {
    ReferenceState arbitrary = s;
    arbitrary.base_linear_velocity = Vec3(0.05, -0.02, 0.03);
    arbitrary.base_angular_velocity = Vec3(-0.01, 0.02, 0.015);
    ReferenceDynamics d2 = proto;
    d2.set_state(arbitrary);
    Eigen::Matrix<double, 12, 1> u;
    u << arbitrary.base_linear_velocity, arbitrary.base_angular_velocity, arbitrary.qd;
    const Vec6 from_jacobians = d2.momentum_matrix() * u;
    Vec6 from_spatial;
    from_spatial << d2.linear_momentum(), d2.angular_momentum();
    c->check_below("(e) momentum: Eq. 8 matrix vs spatial algebra, max abs diff", (from_jacobians - from_spatial).cwiseAbs().maxCoeff(), 1e-11);
  }

  // Zero-momentum state from Eq. 8 has zero momentum in the spatial path.
  c->check_below("(e) state from base_velocity_from_joint_rates: |P|", dyn.linear_momentum().norm(), 1e-12);
  c->check_below("(e) state from base_velocity_from_joint_rates: |L|", dyn.angular_momentum().norm(), 1e-11);

  const ffm::Mat6 jg = dyn.generalized_jacobian();
  const Vec6 twist_jg = jg * s.qd;
  Vec6 twist_spatial;
  twist_spatial << dyn.tcp_linear_velocity(), dyn.tcp_angular_velocity();
  const double twist_scale = twist_jg.norm();
  c->check_below("(e) J_g qd vs TCP twist from spatial velocities, relative", (twist_jg - twist_spatial).norm() / twist_scale, 1e-12);

  // Central difference of the TCP pose along the integrated (zero-torque) motion: +h and -h from s.
  const double h = 1e-4;
  ReferenceDynamics fwd = proto, bwd = proto;
  fwd.set_state(s);
  bwd.set_state(s);
  fwd.step(Vec6::Zero(), h);
  bwd.step(Vec6::Zero(), -h);
  Vec6 twist_fd;
  twist_fd.head<3>() = (fwd.tcp_position() - bwd.tcp_position()) / (2 * h);
  const Eigen::AngleAxisd rel(fwd.tcp_orientation() * bwd.tcp_orientation().conjugate());  // W-frame rotation
  twist_fd.tail<3>() = rel.angle() * rel.axis() / (2 * h);
  const double fd_err = (twist_fd - twist_jg).norm() / twist_scale;
  std::printf("       |J_g qd| = %.4f, central-difference (h = %.0e s) relative error %.3e\n", twist_scale, h, fd_err);
  c->check_below("(e) J_g qd vs central difference of TCP pose from step(), relative", fd_err, 1e-7);

  // Base reaction: from rest, torque for 0.1 s; momentum stays zero, so the base twist the dynamics
  // produce must be the one Eq. 8 predicts from the resulting joint rates.
  {
    ReferenceDynamics d3 = proto;
    ReferenceState rest = s;
    rest.base_linear_velocity.setZero();
    rest.base_angular_velocity.setZero();
    rest.qd.setZero();
    d3.set_state(rest);
    Vec6 tau;
    tau << 4.8, -4.8, 4.8, 2.4, -2.4, 2.4;
    for (int i = 0; i < 100; ++i) d3.step(tau, 1e-3);
    const ReferenceState after = d3.state();
    Vec6 base_dyn;
    base_dyn << after.base_linear_velocity, after.base_angular_velocity;
    const Vec6 base_eq8 = d3.base_velocity_from_joint_rates(after.qd);
    std::printf("       after 0.1 s of torque: |base twist| = %.3e, |qd| = %.3e\n", base_dyn.norm(), after.qd.norm());
    c->check_below("(e) base twist from step() vs Eq. 8 after 0.1 s torque, relative", (base_dyn - base_eq8).norm() / base_dyn.norm(), 1e-9);
  }

  // Joint-space inertias: kinetic energy at zero momentum is 1/2 qd^T H* qd; with the base held still it
  // is 1/2 qd^T H_mm qd. Energies come from the spatial velocities, H* from the CRBA.
  {
    const double t_free = 0.5 * s.qd.dot(dyn.free_floating_joint_inertia() * s.qd);
    c->check_below("(e) 1/2 qd^T H* qd vs kinetic energy at zero momentum, relative", std::abs(t_free - dyn.kinetic_energy()) / t_free, 1e-12);
    ReferenceState fixed = s;
    fixed.base_linear_velocity.setZero();
    fixed.base_angular_velocity.setZero();
    ReferenceDynamics d4 = proto;
    d4.set_state(fixed);
    const double t_fixed = 0.5 * s.qd.dot(d4.fixed_base_joint_inertia() * s.qd);
    c->check_below("(e) 1/2 qd^T H_mm qd vs kinetic energy, base still, relative", std::abs(t_fixed - d4.kinetic_energy()) / t_fixed, 1e-12);
  }
}

void print_joint_inertias(const ReferenceDynamics& proto) {
  ReferenceDynamics dyn = proto;
  dyn.set_state(ReferenceState{});
  std::printf("       at q = 0: diag free-floating H*  = [");
  for (int j = 0; j < 6; ++j) std::printf(" %.4f", dyn.free_floating_joint_inertia()(j, j));
  std::printf(" ] kg m^2\n       at q = 0: diag fixed-base   H_mm = [");
  for (int j = 0; j < 6; ++j) std::printf(" %.4f", dyn.fixed_base_joint_inertia()(j, j));
  std::printf(" ] kg m^2\n");
}

void report_step_cost(const ReferenceDynamics& proto) {
  ReferenceDynamics dyn = proto;
  dyn.set_state(moving_zero_momentum_state(proto));
  const int steps = 20000;
  const Vec6 tau = ffm::reference_sinusoidal_torque(0.1);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < steps; ++i) dyn.step(tau, 1e-3);
  const auto t1 = std::chrono::steady_clock::now();
  const double us = std::chrono::duration<double, std::micro>(t1 - t0).count() / steps;
  std::printf("timing: one RK4 step (4 CRBA + RNEA + 12x12 LDLT evaluations) = %.2f us (%d steps; TCP z %.3f)\n",
              us, steps, dyn.tcp_position().z());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <ffm_arm.urdf> [--timing]\n", argv[0]);
    return 2;
  }
  bool timing = false;
  for (int i = 2; i < argc; ++i) {
    if (std::strcmp(argv[i], "--timing") == 0) {
      timing = true;
    } else {
      std::fprintf(stderr, "unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  try {
    const ReferenceDynamics proto(ffm::load_urdf(argv[1]));
    Checker c;
    check_tcp_at_zero(proto, &c);
    check_rest(proto, &c);
    check_momentum_under_torque(proto, &c);
    check_energy(proto, &c);
    check_self_convergence(proto, &c);
    check_generalized_jacobian(proto, &c);
    print_joint_inertias(proto);
    if (timing) report_step_cost(proto);
    std::printf("%s: %d check(s) failed\n", c.failures() ? "FAILED" : "PASSED", c.failures());
    return c.failures() ? 1 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
