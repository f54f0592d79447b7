#include "ffm_baselines.h"

#include <math.h>
#include <string.h>

#include "ffm_clearance.h"
#include "ffm_crc32.h"
#include "ffm_linalg.h"
#include "ffm_obs.h"

#define NJ FFM_NUM_JOINTS

/* ---- input checks: the core's plausible ranges (ffm_obs_layout.h), one definition for every controller ---- */

static void check_field(double *out, const double *in, int n, int field, uint32_t *faults)
{
    const double lo = ffm_obs_field_lo(field), hi = ffm_obs_field_hi(field);
    int i;
    for (i = 0; i < n; i++) {
        out[i] = in[i];
        if (!isfinite(in[i])) *faults |= FFM_FAULT_INPUT_NONFINITE;
        else if (in[i] < lo || in[i] > hi) *faults |= FFM_FAULT_INPUT_RANGE;
    }
}

/* A quaternion that is not nearly unit is a corrupt measurement, not rounding: fault, as the core does.
 * Within the tolerance it is normalized, so every rotation matrix built from it is orthonormal. */
static void check_quat(double *out, const double *in, int field, uint32_t *faults)
{
    double n;
    int i;
    check_field(out, in, 4, field, faults);
    n = sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3]);
    if (!(fabs(n - 1.0) <= FFM_OBS_QUAT_NORM_TOL)) {
        *faults |= FFM_FAULT_INPUT_QUAT;
        return;
    }
    for (i = 0; i < 4; i++) out[i] /= n;
}

uint32_t ffm_baseline_check_input(ffm_baseline_input *out, const ffm_baseline_input *in)
{
    uint32_t faults = 0;
    if (out == NULL || in == NULL) return FFM_FAULT_NULL_ARG;
    /* the base position is a position like any other: the same 10 m box */
    check_field(out->base_pos, in->base_pos, 3, FFM_OBS_FIELD_ee_pos, &faults);
    check_quat(out->base_quat, in->base_quat, FFM_OBS_FIELD_ee_quat, &faults);
    check_field(out->joint_pos, in->joint_pos, NJ, FFM_OBS_FIELD_joint_pos, &faults);
    check_field(out->joint_vel, in->joint_vel, NJ, FFM_OBS_FIELD_joint_vel, &faults);
    check_field(out->ee_pos, in->ee_pos, 3, FFM_OBS_FIELD_ee_pos, &faults);
    check_quat(out->ee_quat, in->ee_quat, FFM_OBS_FIELD_ee_quat, &faults);
    check_field(out->target_pos, in->target_pos, 3, FFM_OBS_FIELD_target_pos, &faults);
    check_quat(out->target_quat, in->target_quat, FFM_OBS_FIELD_target_quat, &faults);
    check_field(out->obstacle_pos, in->obstacle_pos, 3, FFM_OBS_FIELD_obstacle_pos, &faults);
    return faults;
}

/* ---- helpers ---- */

static double clamp(double v, double bound) { return v > bound ? bound : (v < -bound ? -bound : v); }

/* Joints are continuous: the way from q to q_goal is the short one, in [-pi, pi). */
static double wrap_angle(double a)
{
    const double two_pi = 2.0 * FFM_PI;
    double w = a - two_pi * floor((a + FFM_PI) / two_pi);
    return w >= FFM_PI ? w - two_pi : w;
}

/* x = A^T (A A^T + lambda^2 I)^-1 b: the damped least-squares answer to A x = b (bounded near singularities). */
static int damped_least_squares(double x[NJ], const ffm_mat6 *a, const double b[6], double lambda)
{
    ffm_mat6 aat;
    ffm_lu6 lu;
    double y[6];
    int i, j, k;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) {
            double s = i == j ? lambda * lambda : 0.0;
            for (k = 0; k < NJ; k++) s += a->m[i][k] * a->m[j][k];
            aat.m[i][j] = s;
        }
    if (ffm_lu6_factor(&lu, &aat) != 0) return -1;
    ffm_lu6_solve(y, &lu, b);
    for (k = 0; k < NJ; k++) {
        double s = 0.0;
        for (i = 0; i < 6; i++) s += a->m[i][k] * y[i];
        x[k] = s;
    }
    return 0;
}

static void limit_norm(double v[3], double vmax)
{
    const double n = ffm_v3_norm(v);
    if (n > vmax) {
        int i;
        for (i = 0; i < 3; i++) v[i] *= vmax / n;
    }
}

/* [p_t - p; rotvec(q_t q^-1)]: the pose error the IK and the resolved-rate loop drive to zero, and its norm */
static double pose_error(double e[6], const double p[3], const double q[4], const double p_t[3], const double q_t[4])
{
    int i;
    for (i = 0; i < 3; i++) e[i] = p_t[i] - p[i];
    ffm_rotation_error(&e[3], q_t, q);
    return sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3] + e[4] * e[4] + e[5] * e[5]);
}

/* ---- inverse kinematics: damped least squares on the fixed-base Jacobian, Levenberg-Marquardt damping ---- */

double ffm_ik_solve(double q_out[NJ], int *iterations, const ffm_robot_model *m, const double base_pos[3],
                    const double base_quat[4], const double target_pos[3], const double target_quat[4],
                    const double q_seed[NJ], int max_iterations, double tolerance)
{
    /* A step that does not reduce the error is refused and the damping raised (towards a short gradient
     * step); one that does is taken and the damping lowered (towards Gauss-Newton, fast near the goal).
     * A joint moves at most 0.5 rad per step: the linearization is not trusted further. */
    const double max_step = 0.5, lambda_min = 1e-6, lambda_max = 1e3;
    double q[NJ], e[6], err, lambda = 0.1;
    ffm_fk fk;
    int it = 0, j;
    memcpy(q, q_seed, sizeof q);
    ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);
    err = pose_error(e, fk.tcp_pos, fk.tcp_quat, target_pos, target_quat);
    for (it = 0; it < max_iterations && err > tolerance; it++) {
        ffm_mat6 jac;
        double dq[NJ], q_try[NJ], e_try[6], err_try, biggest = 0.0;
        ffm_fixed_base_jacobian(&jac, &fk);
        if (damped_least_squares(dq, &jac, e, lambda) != 0) break;
        for (j = 0; j < NJ; j++)
            if (fabs(dq[j]) > biggest) biggest = fabs(dq[j]);
        for (j = 0; j < NJ; j++) q_try[j] = q[j] + (biggest > max_step ? dq[j] * (max_step / biggest) : dq[j]);
        ffm_forward_kinematics(&fk, m, base_pos, base_quat, q_try);
        err_try = pose_error(e_try, fk.tcp_pos, fk.tcp_quat, target_pos, target_quat);
        if (err_try < err) {
            memcpy(q, q_try, sizeof q);
            memcpy(e, e_try, sizeof e);
            err = err_try;
            lambda = lambda * 0.5 > lambda_min ? lambda * 0.5 : lambda_min;
        } else {
            lambda = lambda * 4.0 < lambda_max ? lambda * 4.0 : lambda_max;
            ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);   /* the next Jacobian is taken at q */
        }
    }
    memcpy(q_out, q, sizeof q);
    if (iterations != NULL) *iterations = it;
    return err;
}

/* ---- the controllers ---- */

static uint32_t pd_ik(double torque[NJ], ffm_baseline *c, const ffm_baseline_input *in)
{
    const ffm_robot_model *m = c->model;
    int j;
    if (!c->have_goal) {
        /* once per episode: the goal for a base that does not move, at the base pose measured now */
        ffm_fk fk;
        ffm_free_floating_dyn at_start, at_goal;
        double q[NJ], res;
        int its = 0;
        res = ffm_ik_solve(q, &its, m, in->base_pos, in->base_quat, in->target_pos, in->target_quat, in->joint_pos,
                           c->pd.ik_max_iterations, c->pd.ik_tolerance);
        if (!isfinite(res)) return FFM_FAULT_BASELINE_NUMERIC;
        ffm_forward_kinematics(&fk, m, in->base_pos, in->base_quat, in->joint_pos);
        if (ffm_free_floating(&at_start, m, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
        ffm_forward_kinematics(&fk, m, in->base_pos, in->base_quat, q);
        if (ffm_free_floating(&at_goal, m, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
        for (j = 0; j < NJ; j++) {
            /* Each joint a critically damped loop of bandwidth wn on the inertia it would feel if the base
             * were held (the fixed-base arm this controller believes in), the smaller of the start's and the
             * goal's. The larger one is unstable at a 25 ms step: the straight arm's yaw inertia is 0.16
             * kg m^2, the bent arm's 35, and kd dt / I = 2 zeta wn dt (35 / 0.16) = 13 > 2 made joint 1
             * chatter between the torque bounds from the first steps (measured; docs/baselines.md). */
            const double inertia = fmin(at_start.h_fixed.m[j][j], at_goal.h_fixed.m[j][j]);
            c->kp[j] = c->pd.wn * c->pd.wn * inertia;
            c->kd[j] = 2.0 * c->pd.zeta * c->pd.wn * inertia;
            c->q_goal[j] = q[j];
        }
        c->ik_residual = res;
        c->ik_iterations = its;
        c->have_goal = 1;
        c->goals_solved++;
    }
    for (j = 0; j < NJ; j++)
        torque[j] = clamp(c->kp[j] * wrap_angle(c->q_goal[j] - in->joint_pos[j]) - c->kd[j] * in->joint_vel[j],
                          m->effort_limit[j]);
    return 0;
}

static uint32_t resolved_rate(double torque[NJ], const ffm_baseline *c, const ffm_baseline_input *in)
{
    const ffm_resolved_rate_gains *g = &c->rr;
    const ffm_robot_model *m = c->model;
    double e[6], twist[6], qd_des[NJ];
    ffm_fk fk;
    ffm_free_floating_dyn d;
    int j;
    (void)pose_error(e, in->ee_pos, in->ee_quat, in->target_pos, in->target_quat);
    for (j = 0; j < 3; j++) {
        twist[j] = g->kp_lin * e[j];
        twist[3 + j] = g->kp_ang * e[3 + j];
    }
    limit_norm(&twist[0], g->v_max);
    limit_norm(&twist[3], g->w_max);
    ffm_forward_kinematics(&fk, m, in->base_pos, in->base_quat, in->joint_pos);
    if (ffm_free_floating(&d, m, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    if (damped_least_squares(qd_des, &d.jg, twist, g->damping) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    for (j = 0; j < NJ; j++)
        torque[j] = clamp(g->k_vel * d.h_free.m[j][j] * (qd_des[j] - in->joint_vel[j]), m->effort_limit[j]);
    return 0;
}

/* ---- hold-avoid (training/baselines.py::HoldAvoid, step for step) ---- */

/* The coordinated twist: both errors on one line in pose space, at the pace the slower one's speed limit
 * allows, and min(kp_lin, kp_ang) near the goal (HoldAvoid._twist, coordinate = 1). */
static void coordinated_twist(double twist[6], const ffm_hold_avoid_gains *g, const double e[6])
{
    const double np = ffm_v3_norm(&e[0]), nr = ffm_v3_norm(&e[3]);
    double pace = fmin(g->v_max / fmax(np, 1e-12), g->w_max / fmax(nr, 1e-12));
    int i;
    pace = fmin(pace, fmin(g->kp_lin, g->kp_ang));
    for (i = 0; i < 6; i++) twist[i] = pace * e[i];
}

/* Obstacle clearances of links 1..6 and the smallest self clearance at joint angles q (wrapped into
 * [-pi, pi): a wound-up wrist is legal), the base at the origin, the obstacle at o_b in the base frame
 * (HoldAvoid's kinematic copy). */
static void clearances_in_base_frame(double obstacle[NJ], double *self_min, const ffm_robot_model *m,
                                     const double q[NJ], const double o_b[3], double radius)
{
    static const double origin[3] = {0.0, 0.0, 0.0}, identity[4] = {1.0, 0.0, 0.0, 0.0};
    double qw[NJ];
    ffm_fk fk;
    ffm_clearances c;
    int j;
    for (j = 0; j < NJ; j++) qw[j] = wrap_angle(q[j]);
    ffm_forward_kinematics(&fk, m, origin, identity, qw);
    ffm_clearance_compute(&c, m, &fk, o_b, radius);
    for (j = 0; j < NJ; j++) obstacle[j] = c.obstacle[j + 1];
    *self_min = c.self_min;
}

/* The clearances and their gradients in the joint angles (m/rad), the base's reaction to each joint's motion
 * included: finite differences of step eps on the base-frame copy, the obstacle moved by the base's motion
 * (HoldAvoid's _KinematicCopy.gradients). */
static void clearance_gradients(double c_ob[NJ], double g_ob[NJ][NJ], double *c_self, double g_self[NJ],
                                const ffm_robot_model *m, const ffm_fk *fk, const ffm_mat6 *base_twist,
                                const double q[NJ], const double obstacle_w[3], double radius)
{
    const double eps = 1e-4;
    double rel[3], o_b[3];
    int i, j, l;
    for (i = 0; i < 3; i++) rel[i] = obstacle_w[i] - fk->pos[0][i];
    for (i = 0; i < 3; i++) o_b[i] = fk->rot[0].m[0][i] * rel[0] + fk->rot[0].m[1][i] * rel[1] + fk->rot[0].m[2][i] * rel[2];
    clearances_in_base_frame(c_ob, c_self, m, q, o_b, radius);
    for (j = 0; j < NJ; j++) {
        const double v[3] = {base_twist->m[0][j], base_twist->m[1][j], base_twist->m[2][j]};
        const double w[3] = {base_twist->m[3][j], base_twist->m[4][j], base_twist->m[5][j]};
        double wr[3], do_w[3], o1[3], q1[NJ], c1[NJ], s1;
        ffm_v3_cross(wr, w, rel);
        for (i = 0; i < 3; i++) do_w[i] = -(v[i] + wr[i]);   /* the obstacle's velocity as the base sees it, W */
        for (i = 0; i < 3; i++)
            o1[i] = o_b[i] + eps * (fk->rot[0].m[0][i] * do_w[0] + fk->rot[0].m[1][i] * do_w[1] +
                                    fk->rot[0].m[2][i] * do_w[2]);
        for (i = 0; i < NJ; i++) q1[i] = q[i] + (i == j ? eps : 0.0);
        clearances_in_base_frame(c1, &s1, m, q1, o1, radius);
        for (l = 0; l < NJ; l++) g_ob[l][j] = (c1[l] - c_ob[l]) / eps;
        g_self[j] = (s1 - *c_self) / eps;
    }
}

static double dot6(const double a[NJ], const double b[NJ])
{
    double s = 0.0;
    int j;
    for (j = 0; j < NJ; j++) s += a[j] * b[j];
    return s;
}

/* hold-avoid's task: the coordinated twist through J_g, braking-limited (no dampers yet: those are the execution's). */
static uint32_t hold_avoid_task_rates(double qd[NJ], const ffm_baseline *c, const ffm_baseline_input *in,
                                      const ffm_free_floating_dyn *d)
{
    const ffm_hold_avoid_gains *g = &c->ha;
    const ffm_robot_model *m = c->model;
    double e[6], twist[6];
    (void)pose_error(e, in->ee_pos, in->ee_quat, in->target_pos, in->target_quat);
    coordinated_twist(twist, g, e);
    if (damped_least_squares(qd, &d->jg, twist, g->damping) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    if (g->brake > 0.0) {
        int j;
        /* no faster than the torque bounds can stop before the goal: |qd_j| <= sqrt(2 share a_j |dq_j|), dq the
         * joint motion left (J_g^+ e), a_j = u_max_j / H*_jj; the whole vector scaled, so the EE keeps its way */
        double ratio = INFINITY, dq[NJ];
        if (damped_least_squares(dq, &d->jg, e, g->damping) != 0) return FFM_FAULT_BASELINE_NUMERIC;
        for (j = 0; j < NJ; j++) {
            const double share = j < 3 ? g->brake : g->brake_wrist;
            const double a = m->effort_limit[j] / d->h_free.m[j][j];
            if (fabs(qd[j]) > 0.0) {                   /* qd_j = 0: no limit from joint j (Python: inf, skipped) */
                const double r = sqrt(2.0 * share * a * fabs(dq[j])) / fabs(qd[j]);
                if (r < ratio) ratio = r;
            }
        }
        if (ratio < 1.0)
            for (j = 0; j < NJ; j++) qd[j] *= ratio;
    }
    return 0;
}

/* hold-avoid's execution of a joint-rate reference: the velocity dampers, then the joint-rate loop through H*. */
static uint32_t hold_avoid_execute(double torque[NJ], const ffm_baseline *c, const ffm_baseline_input *in,
                                   const ffm_fk *fk, const ffm_free_floating_dyn *d, const double qd_ref[NJ])
{
    const ffm_hold_avoid_gains *g = &c->ha;
    const ffm_robot_model *m = c->model;
    double qd[NJ], u[NJ], scale = 1.0;
    double c_ob[NJ], g_ob[NJ][NJ], c_self, g_self[NJ];
    double rows[NJ + 1][NJ], lows[NJ + 1];
    int n_rows = 0, i, j, it;
    memcpy(qd, qd_ref, sizeof qd);
    /* velocity dampers (Faverjon-Tournassoud): dc/dt >= -xi (c - c_safe) / (c_act - c_safe) near a clearance */
    clearance_gradients(c_ob, g_ob, &c_self, g_self, m, fk, &d->base_twist, in->joint_pos, in->obstacle_pos,
                        g->obstacle_radius);
    for (i = 0; i < NJ; i++)
        if (c_ob[i] < g->c_act && sqrt(dot6(g_ob[i], g_ob[i])) > 1e-6) {
            memcpy(rows[n_rows], g_ob[i], sizeof rows[n_rows]);
            lows[n_rows++] = -g->xi * (c_ob[i] - g->c_safe) / (g->c_act - g->c_safe);
        }
    if (c_self < g->self_act && sqrt(dot6(g_self, g_self)) > 1e-6) {
        memcpy(rows[n_rows], g_self, sizeof rows[n_rows]);
        lows[n_rows++] = -g->xi * (c_self - g->self_safe) / (g->self_act - g->self_safe);
    }
    for (it = 0; it < 10; it++) {   /* cyclic projection onto the violated half-spaces */
        double worst = 0.0;
        for (i = 0; i < n_rows; i++) {
            const double v = lows[i] - dot6(rows[i], qd);
            if (v > 1e-9) {
                const double k = v / dot6(rows[i], rows[i]);
                for (j = 0; j < NJ; j++) qd[j] += rows[i][j] * k;
                if (v > worst) worst = v;
            }
        }
        if (worst < 1e-6) break;
    }
    /* the joint-rate loop through the full H*, the whole vector scaled into the bounds (its direction kept) */
    for (i = 0; i < NJ; i++) {
        double s = 0.0;
        for (j = 0; j < NJ; j++) s += d->h_free.m[i][j] * (qd[j] - in->joint_vel[j]);
        u[i] = g->k_vel * s;
        if (fabs(u[i]) / m->effort_limit[i] > scale) scale = fabs(u[i]) / m->effort_limit[i];
    }
    for (i = 0; i < NJ; i++) torque[i] = scale > 1.0 ? u[i] / scale : u[i];
    /* a division that rounded up past the bound by an ulp is still within it after the clamp */
    for (i = 0; i < NJ; i++) torque[i] = clamp(torque[i], m->effort_limit[i]);
    return 0;
}

static uint32_t hold_avoid(double torque[NJ], const ffm_baseline *c, const ffm_baseline_input *in)
{
    double qd[NJ];
    ffm_fk fk;
    ffm_free_floating_dyn d;
    uint32_t faults;
    ffm_forward_kinematics(&fk, c->model, in->base_pos, in->base_quat, in->joint_pos);
    if (ffm_free_floating(&d, c->model, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    faults = hold_avoid_task_rates(qd, c, in, &d);
    return faults != 0 ? faults : hold_avoid_execute(torque, c, in, &fk, &d, qd);
}

uint32_t ffm_hold_avoid_set_obstacle_radius(ffm_baseline *c, double radius)
{
    if (c == NULL) return FFM_FAULT_NULL_ARG;
    if (!(isfinite(radius) && radius >= 0.0 && radius <= 10.0)) return FFM_FAULT_INPUT_RANGE;
    c->ha.obstacle_radius = radius;
    return 0;
}

uint32_t ffm_baseline_init(ffm_baseline *c, int kind, const ffm_robot_model *m)
{
    if (c == NULL) return FFM_FAULT_NULL_ARG;
    memset(c, 0, sizeof *c);
    c->kind = kind;
    c->model = m;
    /* training/baselines.py::ResolvedRate's defaults (the parity test holds the two together) */
    c->rr.kp_lin = 1.5;
    c->rr.kp_ang = 1.0;
    c->rr.v_max = 0.2;
    c->rr.w_max = 0.4;
    c->rr.damping = 0.05;
    c->rr.k_vel = 8.0;
    /* training/baselines.py::HoldAvoid's defaults (the parity test holds the two together) */
    c->ha.kp_lin = 1.5;
    c->ha.kp_ang = 1.0;
    c->ha.v_max = 0.2;
    c->ha.w_max = 0.4;
    c->ha.damping = 0.05;
    c->ha.k_vel = 8.0;
    c->ha.c_act = 0.25;
    c->ha.c_safe = 0.03;
    c->ha.xi = 0.1;
    c->ha.self_act = 0.04;
    c->ha.self_safe = 0.01;
    c->ha.brake = 0.8;
    c->ha.brake_wrist = 0.4;
    /* the largest radius of the task distribution (training/configs/random.toml): unknown, assume the worst */
    c->ha.obstacle_radius = 0.2;
    /* docs/baselines.md: 1.2 rad/s is what 6 and 3 Nm can drive through the heavy links without saturating
     * for long (sim_ode/studies/reachability.py flies the same loop); critical damping, no overshoot by design */
    c->pd.wn = 1.2;
    c->pd.zeta = 1.0;
    c->pd.ik_max_iterations = 200;
    c->pd.ik_tolerance = 1e-10;
    if (m == NULL) return FFM_FAULT_NULL_ARG;
    if (kind != FFM_CONTROLLER_PD_IK && kind != FFM_CONTROLLER_RESOLVED_RATE && kind != FFM_CONTROLLER_HOLD_AVOID)
        return FFM_FAULT_POLICY_SHAPE;
    return 0;
}

uint32_t ffm_pd_ik_set_gains(ffm_baseline *c, double wn, double zeta)
{
    if (c == NULL) return FFM_FAULT_NULL_ARG;
    if (!(isfinite(wn) && wn > 0.0 && isfinite(zeta) && zeta > 0.0)) return FFM_FAULT_INPUT_RANGE;
    c->pd.wn = wn;
    c->pd.zeta = zeta;
    return 0;
}

void ffm_baseline_new_episode(ffm_baseline *c)
{
    if (c != NULL) c->have_goal = 0;
}

/* The output check: what leaves is finite and within the bounds, or it does not leave (all zero on any fault). */
static uint32_t checked_torque(double torque[NJ], const ffm_robot_model *m, uint32_t faults)
{
    int j;
    for (j = 0; j < NJ && faults == 0; j++) {
        if (!isfinite(torque[j])) faults |= FFM_FAULT_OUTPUT_NONFINITE;
        else if (fabs(torque[j]) > m->effort_limit[j]) faults |= FFM_FAULT_OUTPUT_RANGE;
    }
    if (faults != 0)
        for (j = 0; j < NJ; j++) torque[j] = 0.0;
    return faults;
}

uint32_t ffm_baseline_act(double torque[NJ], ffm_baseline *c, const ffm_baseline_input *in)
{
    ffm_baseline_input x;
    uint32_t faults;
    int j;
    if (torque == NULL) return FFM_FAULT_NULL_ARG;
    for (j = 0; j < NJ; j++) torque[j] = 0.0;
    if (c == NULL || in == NULL || c->model == NULL) return FFM_FAULT_NULL_ARG;
    faults = ffm_baseline_check_input(&x, in);
    if (faults != 0) return faults;
    if (c->kind == FFM_CONTROLLER_PD_IK) faults = pd_ik(torque, c, &x);
    else if (c->kind == FFM_CONTROLLER_RESOLVED_RATE) faults = resolved_rate(torque, c, &x);
    else if (c->kind == FFM_CONTROLLER_HOLD_AVOID) faults = hold_avoid(torque, c, &x);
    else faults = FFM_FAULT_POLICY_SHAPE;
    return checked_torque(torque, c->model, faults);
}

uint32_t ffm_hold_avoid_rates(double qd[NJ], const ffm_baseline *c, const ffm_baseline_input *in)
{
    ffm_baseline_input x;
    ffm_fk fk;
    ffm_free_floating_dyn d;
    uint32_t faults;
    int j;
    if (qd == NULL) return FFM_FAULT_NULL_ARG;
    for (j = 0; j < NJ; j++) qd[j] = 0.0;
    if (c == NULL || in == NULL || c->model == NULL) return FFM_FAULT_NULL_ARG;
    if (c->kind != FFM_CONTROLLER_HOLD_AVOID) return FFM_FAULT_POLICY_SHAPE;
    faults = ffm_baseline_check_input(&x, in);
    if (faults != 0) return faults;
    ffm_forward_kinematics(&fk, c->model, x.base_pos, x.base_quat, x.joint_pos);
    if (ffm_free_floating(&d, c->model, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    faults = hold_avoid_task_rates(qd, c, &x, &d);
    for (j = 0; j < NJ && faults == 0; j++)
        if (!isfinite(qd[j])) faults |= FFM_FAULT_OUTPUT_NONFINITE;
    if (faults != 0)
        for (j = 0; j < NJ; j++) qd[j] = 0.0;
    return faults;
}

uint32_t ffm_hold_avoid_execute(double torque[NJ], const ffm_baseline *c, const ffm_baseline_input *in,
                                const double qd_ref[NJ])
{
    ffm_baseline_input x;
    ffm_fk fk;
    ffm_free_floating_dyn d;
    uint32_t faults;
    int j;
    if (torque == NULL) return FFM_FAULT_NULL_ARG;
    for (j = 0; j < NJ; j++) torque[j] = 0.0;
    if (c == NULL || in == NULL || qd_ref == NULL || c->model == NULL) return FFM_FAULT_NULL_ARG;
    if (c->kind != FFM_CONTROLLER_HOLD_AVOID) return FFM_FAULT_POLICY_SHAPE;
    for (j = 0; j < NJ; j++)   /* the reference is a command from outside this file: checked like a measurement */
        if (!(isfinite(qd_ref[j]) && fabs(qd_ref[j]) <= FFM_RATE_REF_MAX)) return FFM_FAULT_INPUT_RANGE;
    faults = ffm_baseline_check_input(&x, in);
    if (faults != 0) return faults;
    ffm_forward_kinematics(&fk, c->model, x.base_pos, x.base_quat, x.joint_pos);
    if (ffm_free_floating(&d, c->model, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    return checked_torque(torque, c->model, hold_avoid_execute(torque, c, &x, &fk, &d, qd_ref));
}

/* ---- identity ---- */

/* every hold-avoid gain is in its identity (14 below): a field added to the struct and not there stops the build */
typedef char ffm_hold_avoid_identity_covers_gains[(sizeof(ffm_hold_avoid_gains) == 14 * sizeof(double)) ? 1 : -1];

static uint32_t crc_double(uint32_t crc, double v)
{
    unsigned char b[8];
    uint64_t u;
    int i;
    memcpy(&u, &v, sizeof u);
    for (i = 0; i < 8; i++) b[i] = (unsigned char)((u >> (8 * i)) & 0xFFu);   /* little-endian on any host */
    return ffm_crc32_bytes(crc, b, sizeof b);
}

uint32_t ffm_baseline_identity(const ffm_baseline *c)
{
    const char *name;
    uint32_t crc;
    if (c == NULL || c->model == NULL) return 0;
    name = ffm_controller_name(c->kind);
    if (name == NULL) return 0;
    crc = ffm_crc32_bytes(0, (const unsigned char *)name, strlen(name));
    if (c->kind == FFM_CONTROLLER_RESOLVED_RATE) {
        crc = crc_double(crc, c->rr.kp_lin);
        crc = crc_double(crc, c->rr.kp_ang);
        crc = crc_double(crc, c->rr.v_max);
        crc = crc_double(crc, c->rr.w_max);
        crc = crc_double(crc, c->rr.damping);
        crc = crc_double(crc, c->rr.k_vel);
    } else if (c->kind == FFM_CONTROLLER_HOLD_AVOID) {
        const ffm_hold_avoid_gains *g = &c->ha;
        const double v[] = {g->kp_lin, g->kp_ang, g->v_max, g->w_max, g->damping, g->k_vel, g->c_act, g->c_safe,
                            g->xi, g->self_act, g->self_safe, g->brake, g->brake_wrist, g->obstacle_radius};
        size_t i;
        for (i = 0; i < sizeof v / sizeof v[0]; i++) crc = crc_double(crc, v[i]);
    } else {
        crc = crc_double(crc, c->pd.wn);
        crc = crc_double(crc, c->pd.zeta);
        crc = crc_double(crc, (double)c->pd.ik_max_iterations);
        crc = crc_double(crc, c->pd.ik_tolerance);
    }
    return crc_double(crc, (double)c->model->urdf_crc32);
}

const char *ffm_controller_name(int kind)
{
    switch (kind) {
    case FFM_CONTROLLER_MLP: return "mlp";
    case FFM_CONTROLLER_PD_IK: return "pd-ik";
    case FFM_CONTROLLER_RESOLVED_RATE: return "resolved-rate";
    case FFM_CONTROLLER_HOLD_AVOID: return "hold-avoid";
    default: return NULL;
    }
}

int ffm_controller_from_name(const char *name)
{
    int k;
    if (name == NULL) return -1;
    for (k = FFM_CONTROLLER_MLP; k <= FFM_CONTROLLER_HOLD_AVOID; k++)
        if (strcmp(name, ffm_controller_name(k)) == 0) return k;
    return -1;
}

size_t ffm_baseline_size(void) { return sizeof(ffm_baseline); }
