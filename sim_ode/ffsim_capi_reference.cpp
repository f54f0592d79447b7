// The C ABI's window onto the independent reference dynamics (RK4, Featherstone) of the same URDF.
#include <algorithm>
#include <cmath>
#include <exception>

#include "ffsim.h"
#include "ffsim_internal.hpp"
#include "reference_dynamics.hpp"

namespace {

void put3(double* out, const ffm::Vec3& v) { for (int i = 0; i < 3; ++i) out[i] = v[i]; }
void put4(double* out, const ffm::Quat& q) { out[0] = q.w(); out[1] = q.x(); out[2] = q.y(); out[3] = q.z(); }

// The reference at the simulator's current joint angles and base pose, with zero velocity.
ffm::ReferenceDynamics reference_at(const ffsim& sim, bool at_rest_initial) {
  ffm::ReferenceDynamics ref(sim.model);
  ffm::ReferenceState st;
  const ffm::Simulator& s = *sim.sim;
  if (at_rest_initial) {
    for (int j = 0; j < ffm::kNumJoints; ++j) st.q[j] = s.scenario().initial_joint_pos[j];
  } else {
    const ffm::Joints q = s.joint_pos();
    for (int j = 0; j < ffm::kNumJoints; ++j) st.q[j] = q[j];
    st.base_position = s.base_pos();
    st.base_orientation = s.base_quat();
  }
  ref.set_state(st);
  return ref;
}

void fill_state(const ffm::ReferenceDynamics& ref, const ffm::Scenario& sc, double t, int64_t step, const ffm::Vec6& tau, ffsim_state* out) {
  const ffm::ReferenceState st = ref.state();
  out->sim_time[0] = t;
  out->step[0] = static_cast<double>(step);
  put3(out->base_pos, st.base_position);
  ffm::Quat qb = st.base_orientation.normalized();
  if (qb.w() < 0) qb.coeffs() = -qb.coeffs();
  put4(out->base_quat, qb);
  put3(out->base_lin_vel, st.base_linear_velocity);
  put3(out->base_ang_vel, st.base_angular_velocity);
  for (int j = 0; j < ffm::kNumJoints; ++j) {
    out->joint_pos[j] = st.q[j];
    out->joint_vel[j] = st.qd[j];
    out->applied_torque[j] = tau[j];
  }
  put3(out->ee_pos, ref.tcp_position());
  put4(out->ee_quat, ref.tcp_orientation());
  put3(out->ee_lin_vel, ref.tcp_linear_velocity());
  put3(out->ee_ang_vel, ref.tcp_angular_velocity());
  put3(out->target_pos, ffm::target_pos_at(sc, t));
  put4(out->target_quat, ffm::target_quat_at(sc, t));
  put3(out->target_lin_vel, sc.target_lin_vel);
  put3(out->target_ang_vel, sc.target_ang_vel);
  put3(out->obstacle_pos, sc.obstacle_pos);
}

template <class F>
int guarded(const ffsim* sim, F&& f) {
  if (!sim) return FFSIM_EINVAL;
  try {
    f();
    return FFSIM_OK;
  } catch (const std::exception& e) {
    const_cast<ffsim*>(sim)->error = e.what();
    return FFSIM_EINTERNAL;
  }
}

}  // namespace

extern "C" {

int ffsim_reference_rollout(const ffsim* sim, const double* torques, int n_steps, double rk4_dt, ffsim_state* out) {
  if (!sim || !out || n_steps < 0 || (n_steps > 0 && !torques) || !(rk4_dt > 0.0) || !(rk4_dt <= 0.025)) return FFSIM_EINVAL;
  return guarded(sim, [&] {
    ffm::ReferenceDynamics ref = reference_at(*sim, true);
    const ffm::Scenario& sc = sim->sim->scenario();
    const double control_dt = sim->sim->config().control_dt;
    const int sub = static_cast<int>(std::ceil(control_dt / rk4_dt - 1e-9));
    const double h = control_dt / sub;
    ffm::Vec6 tau = ffm::Vec6::Zero();
    fill_state(ref, sc, 0.0, 0, tau, &out[0]);
    for (int k = 0; k < n_steps; ++k) {
      for (int j = 0; j < ffm::kNumJoints; ++j) {
        const double lim = sim->model.joints[j].effort_limit;
        const double u = torques[6 * k + j];
        tau[j] = std::isfinite(u) ? std::clamp(u, -lim, lim) : 0.0;
      }
      for (int i = 0; i < sub; ++i) ref.step(tau, h);
      fill_state(ref, sc, (k + 1) * control_dt, k + 1, tau, &out[k + 1]);
    }
  });
}

int ffsim_reference_jacobian(const ffsim* sim, double out_jg[36]) {
  if (!sim || !out_jg) return FFSIM_EINVAL;
  return guarded(sim, [&] {
    const ffm::Mat6 jg = reference_at(*sim, false).generalized_jacobian();
    for (int r = 0; r < 6; ++r) for (int c = 0; c < 6; ++c) out_jg[6 * r + c] = jg(r, c);
  });
}

int ffsim_reference_base_twist(const ffsim* sim, const double qd[FFSIM_NUM_JOINTS], double out_twist[6]) {
  if (!sim || !qd || !out_twist) return FFSIM_EINVAL;
  return guarded(sim, [&] {
    ffm::Vec6 rates;
    for (int j = 0; j < 6; ++j) rates[j] = qd[j];
    const ffm::Vec6 tw = reference_at(*sim, false).base_velocity_from_joint_rates(rates);
    for (int i = 0; i < 6; ++i) out_twist[i] = tw[i];
  });
}

int ffsim_reference_joint_inertia(const ffsim* sim, double out_free[36], double out_fixed[36]) {
  if (!sim || !out_free || !out_fixed) return FFSIM_EINVAL;
  return guarded(sim, [&] {
    const ffm::ReferenceDynamics ref = reference_at(*sim, false);
    const ffm::Mat6 f = ref.free_floating_joint_inertia(), x = ref.fixed_base_joint_inertia();
    for (int r = 0; r < 6; ++r) for (int c = 0; c < 6; ++c) { out_free[6 * r + c] = f(r, c); out_fixed[6 * r + c] = x(r, c); }
  });
}

}  // extern "C"
