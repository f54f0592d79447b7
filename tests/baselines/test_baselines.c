/* cmocka tests of the baselines' C side: kinematics against finite differences and limits, the 6x6 solve,
 * input guards (every field, NaN / range / non-unit quaternion -> fault and zero torque), torque bounds on
 * random states, IK convergence, pd-ik's once-per-episode goal. Parity with the simulator's reference
 * model and with training/baselines.py is tests/baselines/test_parity.py. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "ffm_baselines.h"
#include "ffm_clearance.h"
#include "ffm_kinematics.h"
#include "ffm_linalg.h"
#include "ffm_obs_layout.h"
#include "ffm_robot_model.h"

#define NJ FFM_NUM_JOINTS
#define N_INPUT ((int)(sizeof(ffm_baseline_input) / sizeof(double)))
#define N_KINDS 3   /* the classical controllers: pd-ik, resolved-rate, hold-avoid */

static const double identity_quat[4] = {1, 0, 0, 0};
static const double paper_target_pos[3] = {0.8, 0.0, 1.6};
static const double paper_target_quat[4] = {0.70710678118654752, 0.0, 0.70710678118654752, 0.0};

/* xorshift64*: the same numbers on every host, no libc rand() state */
static double uniform(uint64_t *s, double lo, double hi)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return lo + (hi - lo) * (double)((*s * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

static void random_quat(double q[4], uint64_t *s)
{
    double n = 0.0;
    int i;
    for (i = 0; i < 4; i++) {
        q[i] = uniform(s, -1, 1);
        n += q[i] * q[i];
    }
    n = sqrt(n);
    for (i = 0; i < 4; i++) q[i] /= n;
    if (q[0] < 0)
        for (i = 0; i < 4; i++) q[i] = -q[i];
}

/* A plausible measured state: random configuration and base attitude, EE from the model, target nearby. */
static ffm_baseline_input random_input(uint64_t *s)
{
    ffm_baseline_input in;
    ffm_fk fk;
    int i;
    memset(&in, 0, sizeof in);
    for (i = 0; i < 3; i++) in.base_pos[i] = uniform(s, -0.05, 0.05);
    random_quat(in.base_quat, s);
    for (i = 0; i < NJ; i++) {
        in.joint_pos[i] = uniform(s, -FFM_PI, FFM_PI);
        in.joint_vel[i] = uniform(s, -3, 3);
    }
    ffm_forward_kinematics(&fk, ffm_robot_model_urdf(), in.base_pos, in.base_quat, in.joint_pos);
    memcpy(in.ee_pos, fk.tcp_pos, sizeof in.ee_pos);
    memcpy(in.ee_quat, fk.tcp_quat, sizeof in.ee_quat);
    for (i = 0; i < 3; i++) in.target_pos[i] = in.ee_pos[i] + uniform(s, -1, 1);
    random_quat(in.target_quat, s);
    /* near the arm's reach, so hold-avoid's dampers act on some of these states */
    for (i = 0; i < 3; i++) in.obstacle_pos[i] = in.ee_pos[i] + uniform(s, -0.6, 0.6);
    return in;
}

/* The paper's start: base at the origin, arm straight up, at rest. */
static ffm_baseline_input paper_start(void)
{
    ffm_baseline_input in;
    memset(&in, 0, sizeof in);
    memcpy(in.base_quat, identity_quat, sizeof in.base_quat);
    in.ee_pos[2] = 2.675;
    memcpy(in.ee_quat, identity_quat, sizeof in.ee_quat);
    memcpy(in.target_pos, paper_target_pos, sizeof in.target_pos);
    memcpy(in.target_quat, paper_target_quat, sizeof in.target_quat);
    in.obstacle_pos[0] = 2.0;        /* well clear of the arm: no damper acts */
    in.obstacle_pos[2] = 1.0;
    return in;
}

/* ---- linear algebra ---- */

static void test_lu6_pivots_and_solves(void **unused)
{
    /* a zero in the corner: no solve without a row exchange */
    ffm_mat6 a = {{{0, 2, 0, 0, 0, 1}, {3, 0, 1, 0, 0, 0}, {0, 1, 4, 1, 0, 0},
                   {1, 0, 0, 5, 1, 0}, {0, 0, 1, 0, 6, 1}, {1, 0, 0, 1, 0, 7}}};
    const double x_true[6] = {1, -2, 3, -4, 5, -6};
    double b[6], x[6];
    ffm_lu6 lu;
    int i, j;
    (void)unused;
    for (i = 0; i < 6; i++) {
        b[i] = 0;
        for (j = 0; j < 6; j++) b[i] += a.m[i][j] * x_true[j];
    }
    assert_int_equal(ffm_lu6_factor(&lu, &a), 0);
    ffm_lu6_solve(x, &lu, b);
    for (i = 0; i < 6; i++) assert_float_equal(x[i], x_true[i], 1e-12);
    ffm_lu6_solve(b, &lu, b);   /* in place */
    for (i = 0; i < 6; i++) assert_float_equal(b[i], x_true[i], 1e-12);
    /* singular: row 5 = row 0 + row 1 */
    for (j = 0; j < 6; j++) a.m[5][j] = a.m[0][j] + a.m[1][j];
    assert_int_equal(ffm_lu6_factor(&lu, &a), -1);
    a.m[5][5] = NAN;
    assert_int_equal(ffm_lu6_factor(&lu, &a), -1);
    memset(&a, 0, sizeof a);
    assert_int_equal(ffm_lu6_factor(&lu, &a), -1);
}

static void test_quaternion_round_trip_and_rotation_error(void **unused)
{
    uint64_t s = 7;
    int k, i;
    (void)unused;
    for (k = 0; k < 200; k++) {
        double q[4], back[4], e[3], q2[4];
        ffm_mat3 r;
        random_quat(q, &s);
        ffm_quat_to_m3(&r, q);
        ffm_m3_to_quat(back, &r);
        for (i = 0; i < 4; i++) assert_float_equal(back[i], q[i], 1e-12);
        /* the error from q to itself is zero; to q turned by 0.3 rad about z it is (0, 0, 0.3) */
        ffm_rotation_error(e, q, q);
        for (i = 0; i < 3; i++) assert_float_equal(e[i], 0.0, 1e-12);
        {
            const double turn[4] = {cos(0.15), 0, 0, sin(0.15)};
            ffm_quat_mul(q2, turn, q);
        }
        ffm_rotation_error(e, q2, q);
        assert_float_equal(e[0], 0.0, 1e-12);
        assert_float_equal(e[1], 0.0, 1e-12);
        assert_float_equal(e[2], 0.3, 1e-12);
    }
}

/* ---- kinematics ---- */

static void test_fk_at_zero_is_the_papers_start(void **unused)
{
    const double zero[3] = {0, 0, 0}, q[NJ] = {0};
    double p[3], quat[4];
    (void)unused;
    assert_int_equal(ffm_kin_tcp_pose(p, quat, ffm_robot_model_urdf(), zero, identity_quat, q), 0);
    assert_float_equal(p[0], 0.0, 1e-15);
    assert_float_equal(p[1], 0.0, 1e-15);
    assert_float_equal(p[2], 2.675, 1e-12);   /* SPEC 4: the initial EE position */
    assert_float_equal(quat[0], 1.0, 1e-15);
    assert_int_equal(ffm_kin_tcp_pose(NULL, quat, ffm_robot_model_urdf(), zero, identity_quat, q), -1);
}

static void test_fixed_base_jacobian_matches_finite_differences(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    const double h = 1e-6;
    uint64_t s = 11;
    int k, i, j;
    (void)unused;
    for (k = 0; k < 20; k++) {
        ffm_baseline_input in = random_input(&s);
        ffm_fk fk, plus, minus;
        ffm_mat6 jac;
        ffm_forward_kinematics(&fk, m, in.base_pos, in.base_quat, in.joint_pos);
        ffm_fixed_base_jacobian(&jac, &fk);
        for (j = 0; j < NJ; j++) {
            double q[NJ], w[3];
            memcpy(q, in.joint_pos, sizeof q);
            q[j] += h;
            ffm_forward_kinematics(&plus, m, in.base_pos, in.base_quat, q);
            q[j] -= 2 * h;
            ffm_forward_kinematics(&minus, m, in.base_pos, in.base_quat, q);
            ffm_rotation_error(w, plus.tcp_quat, minus.tcp_quat);
            for (i = 0; i < 3; i++) {
                assert_float_equal(jac.m[i][j], (plus.tcp_pos[i] - minus.tcp_pos[i]) / (2 * h), 1e-8);
                assert_float_equal(jac.m[3 + i][j], w[i] / (2 * h), 1e-8);
            }
        }
    }
}

static void test_free_floating_inertia_is_symmetric_positive_and_below_the_fixed_base_one(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    uint64_t s = 13;
    int k, i, j, t;
    (void)unused;
    for (k = 0; k < 50; k++) {
        ffm_baseline_input in = random_input(&s);
        ffm_fk fk;
        ffm_free_floating_dyn d;
        ffm_forward_kinematics(&fk, m, in.base_pos, in.base_quat, in.joint_pos);
        assert_int_equal(ffm_free_floating(&d, m, &fk), 0);
        for (i = 0; i < NJ; i++)
            for (j = 0; j < NJ; j++) {
                assert_true(d.h_free.m[i][j] == d.h_free.m[j][i]);
                assert_float_equal(d.h_fixed.m[i][j], d.h_fixed.m[j][i], 1e-9);
            }
        /* H_fixed - H* = H_bm^T H_bb^-1 H_bm >= 0: a free base gives way, so the joints feel less inertia */
        for (t = 0; t < 10; t++) {
            double x[NJ], free_e = 0, fixed_e = 0;
            for (i = 0; i < NJ; i++) x[i] = uniform(&s, -1, 1);
            for (i = 0; i < NJ; i++)
                for (j = 0; j < NJ; j++) {
                    free_e += x[i] * d.h_free.m[i][j] * x[j];
                    fixed_e += x[i] * d.h_fixed.m[i][j] * x[j];
                }
            assert_true(free_e > 0.0);
            assert_true(fixed_e >= free_e - 1e-9 * fixed_e);
        }
    }
}

static void test_generalized_jacobian_is_the_fixed_one_for_an_immovable_base(void **unused)
{
    /* Eq. 9: J_g = J_m - J_b M_b^-1 M_m; with a base a million million times heavier, M_b^-1 -> 0 */
    ffm_robot_model heavy = *ffm_robot_model_urdf();
    uint64_t s = 17;
    int k, i, j;
    (void)unused;
    heavy.mass[0] *= 1e12;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) heavy.inertia[0].m[i][j] *= 1e12;
    for (k = 0; k < 10; k++) {
        ffm_baseline_input in = random_input(&s);
        ffm_fk fk;
        ffm_free_floating_dyn d;
        ffm_mat6 jm;
        ffm_forward_kinematics(&fk, &heavy, in.base_pos, in.base_quat, in.joint_pos);
        assert_int_equal(ffm_free_floating(&d, &heavy, &fk), 0);
        ffm_fixed_base_jacobian(&jm, &fk);
        for (i = 0; i < 6; i++)
            for (j = 0; j < NJ; j++) assert_float_equal(d.jg.m[i][j], jm.m[i][j], 1e-9);
        for (i = 0; i < NJ; i++) assert_float_equal(d.h_free.m[i][i], d.h_fixed.m[i][i], 1e-9 * d.h_fixed.m[i][i]);
    }
    /* and with the real base they differ: the base's reaction is what J_g is for */
    {
        ffm_baseline_input in = random_input(&s);
        ffm_fk fk;
        ffm_free_floating_dyn d;
        ffm_mat6 jm;
        double diff = 0.0;
        ffm_forward_kinematics(&fk, ffm_robot_model_urdf(), in.base_pos, in.base_quat, in.joint_pos);
        assert_int_equal(ffm_free_floating(&d, ffm_robot_model_urdf(), &fk), 0);
        ffm_fixed_base_jacobian(&jm, &fk);
        for (i = 0; i < 6; i++)
            for (j = 0; j < NJ; j++) diff = fmax(diff, fabs(d.jg.m[i][j] - jm.m[i][j]));
        assert_true(diff > 1e-3);
    }
}

/* ---- input guards ---- */

static void assert_zero(const double torque[NJ])
{
    int j;
    for (j = 0; j < NJ; j++) assert_true(torque[j] == 0.0);
}

static void test_every_nonfinite_component_faults_with_zero_torque(void **unused)
{
    const int kinds[N_KINDS] = {FFM_CONTROLLER_PD_IK, FFM_CONTROLLER_RESOLVED_RATE, FFM_CONTROLLER_HOLD_AVOID};
    const double bad[2] = {NAN, INFINITY};
    int k, i, b;
    (void)unused;
    for (k = 0; k < N_KINDS; k++)
        for (b = 0; b < 2; b++)
            for (i = 0; i < N_INPUT; i++) {
                ffm_baseline c;
                ffm_baseline_input in = paper_start();
                double torque[NJ] = {1, 1, 1, 1, 1, 1};
                uint32_t f;
                assert_int_equal(ffm_baseline_init(&c, kinds[k], ffm_robot_model_urdf()), 0);
                ((double *)(void *)&in)[i] = bad[b];
                f = ffm_baseline_act(torque, &c, &in);
                assert_true(f & FFM_FAULT_INPUT_NONFINITE);
                assert_zero(torque);
                assert_int_equal(c.have_goal, 0);   /* pd-ik never solves its goal on a bad state */
            }
}

static void test_non_unit_quaternions_fault(void **unused)
{
    const int kinds[N_KINDS] = {FFM_CONTROLLER_PD_IK, FFM_CONTROLLER_RESOLVED_RATE, FFM_CONTROLLER_HOLD_AVOID};
    int k, which;
    (void)unused;
    for (k = 0; k < N_KINDS; k++)
        for (which = 0; which < 3; which++) {
            ffm_baseline c;
            ffm_baseline_input in = paper_start();
            double *q = which == 0 ? in.base_quat : which == 1 ? in.ee_quat : in.target_quat;
            double torque[NJ];
            int i;
            assert_int_equal(ffm_baseline_init(&c, kinds[k], ffm_robot_model_urdf()), 0);
            for (i = 0; i < 4; i++) q[i] *= 0.5;                       /* norm 0.5 */
            assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_QUAT);
            assert_zero(torque);
            for (i = 0; i < 4; i++) q[i] = 0.0;                        /* no rotation at all */
            assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_QUAT);
            assert_zero(torque);
            q[0] = 1.05;                                                /* rounding-sized: normalized, flown */
            assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
        }
}

static void test_out_of_range_and_null_inputs_fault(void **unused)
{
    ffm_baseline c;
    ffm_baseline_input in = paper_start();
    double torque[NJ];
    (void)unused;
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_RESOLVED_RATE, ffm_robot_model_urdf()), 0);
    in.joint_vel[2] = 25.0;          /* beyond 20 rad/s, twice the URDF's velocity limit */
    assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_RANGE);
    assert_zero(torque);
    in = paper_start();
    in.base_pos[0] = 11.0;           /* outside the 10 m box */
    assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_RANGE);
    in = paper_start();
    in.joint_pos[5] = 1001.0;        /* continuous joints wind up, but not a thousand radians */
    assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_RANGE);
    in = paper_start();
    assert_int_equal(ffm_baseline_act(NULL, &c, &in), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_baseline_act(torque, NULL, &in), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_baseline_act(torque, &c, NULL), FFM_FAULT_NULL_ARG);
    assert_zero(torque);
    /* an unknown controller or no model: refused at init, and every act faults */
    assert_int_equal(ffm_baseline_init(&c, 7, ffm_robot_model_urdf()), FFM_FAULT_POLICY_SHAPE);
    assert_int_not_equal(ffm_baseline_act(torque, &c, &in), 0);
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_MLP, ffm_robot_model_urdf()), FFM_FAULT_POLICY_SHAPE);
    assert_int_not_equal(ffm_baseline_act(torque, &c, &in), 0);
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_PD_IK, NULL), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_baseline_act(torque, &c, &in), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_baseline_init(NULL, FFM_CONTROLLER_PD_IK, ffm_robot_model_urdf()), FFM_FAULT_NULL_ARG);
}

/* ---- torques ---- */

static void test_torques_stay_within_the_bounds_on_random_states(void **unused)
{
    const int kinds[N_KINDS] = {FFM_CONTROLLER_PD_IK, FFM_CONTROLLER_RESOLVED_RATE, FFM_CONTROLLER_HOLD_AVOID};
    const ffm_robot_model *m = ffm_robot_model_urdf();
    uint64_t s = 23;
    int k, n, j, saturated = 0, inside = 0;
    (void)unused;
    for (k = 0; k < N_KINDS; k++)
        for (n = 0; n < 500; n++) {
            ffm_baseline c;
            ffm_baseline_input in = random_input(&s);
            double torque[NJ];
            assert_int_equal(ffm_baseline_init(&c, kinds[k], m), 0);
            assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
            for (j = 0; j < NJ; j++) {
                assert_true(isfinite(torque[j]));
                assert_true(fabs(torque[j]) <= m->effort_limit[j]);
                if (fabs(torque[j]) == m->effort_limit[j]) saturated++;
                else inside++;
            }
        }
    assert_true(saturated > 100 && inside > 100);   /* both the clamp and the linear region were exercised */
}

/* hold-avoid in halves (mlp-rate flies a policy's rates through the second): the whole is exactly the halves. */
static void test_hold_avoid_is_its_task_rates_executed(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    uint64_t s = 29;
    int n, j, moved = 0;
    (void)unused;
    for (n = 0; n < 300; n++) {
        ffm_baseline c;
        ffm_baseline_input in = random_input(&s);
        double whole[NJ], qd[NJ], halves[NJ];
        assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_HOLD_AVOID, m), 0);
        assert_int_equal(ffm_baseline_act(whole, &c, &in), 0);
        assert_int_equal(ffm_hold_avoid_rates(qd, &c, &in), 0);
        assert_int_equal(ffm_hold_avoid_execute(halves, &c, &in, qd), 0);
        assert_memory_equal(whole, halves, sizeof whole);
        for (j = 0; j < NJ; j++) if (qd[j] != 0.0) moved++;
    }
    assert_true(moved > 1000);   /* the rates were not trivially zero */
}

/* The reference is a command from outside the file: every component finite and within FFM_RATE_REF_MAX, else no
 * torque; the state is checked as ffm_baseline_act checks it; only hold-avoid has halves. */
static void test_rate_execution_refuses_bad_references_and_states(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    const double bad[] = {NAN, INFINITY, -INFINITY, FFM_RATE_REF_MAX * 1.0001, -FFM_RATE_REF_MAX - 1.0, 1e300};
    ffm_baseline c, rr;
    ffm_baseline_input in = paper_start();
    double torque[NJ], qd[NJ] = {0.1, -0.2, 0.3, -0.4, 0.5, -0.6};
    size_t b;
    int j;
    (void)unused;
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_HOLD_AVOID, m), 0);
    assert_int_equal(ffm_baseline_init(&rr, FFM_CONTROLLER_RESOLVED_RATE, m), 0);
    assert_int_equal(ffm_hold_avoid_execute(torque, &c, &in, qd), 0);
    for (j = 0; j < NJ; j++) assert_true(fabs(torque[j]) > 0.0);   /* a reference the arm is not at: it moves */
    for (b = 0; b < sizeof bad / sizeof bad[0]; b++)
        for (j = 0; j < NJ; j++) {
            double q2[NJ];
            int k;
            memcpy(q2, qd, sizeof q2);
            q2[j] = bad[b];
            assert_int_equal(ffm_hold_avoid_execute(torque, &c, &in, q2), FFM_FAULT_INPUT_RANGE);
            for (k = 0; k < NJ; k++) assert_true(torque[k] == 0.0);
        }
    {   /* the bound itself is a reference it flies, within the torque bounds */
        double edge[NJ];
        for (j = 0; j < NJ; j++) edge[j] = j % 2 ? -FFM_RATE_REF_MAX : FFM_RATE_REF_MAX;
        assert_int_equal(ffm_hold_avoid_execute(torque, &c, &in, edge), 0);
        for (j = 0; j < NJ; j++) assert_true(fabs(torque[j]) <= m->effort_limit[j]);
    }
    in.joint_vel[2] = NAN;
    assert_int_not_equal(ffm_hold_avoid_execute(torque, &c, &in, qd), 0);
    for (j = 0; j < NJ; j++) assert_true(torque[j] == 0.0);
    assert_int_not_equal(ffm_hold_avoid_rates(qd, &c, &in), 0);
    for (j = 0; j < NJ; j++) assert_true(qd[j] == 0.0);
    in = paper_start();
    qd[0] = 0.1;
    assert_int_equal(ffm_hold_avoid_execute(torque, &rr, &in, qd), FFM_FAULT_POLICY_SHAPE);
    assert_int_equal(ffm_hold_avoid_rates(qd, &rr, &in), FFM_FAULT_POLICY_SHAPE);
    assert_int_equal(ffm_hold_avoid_execute(torque, NULL, &in, qd), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_hold_avoid_execute(torque, &c, NULL, qd), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_hold_avoid_execute(torque, &c, &in, NULL), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_hold_avoid_execute(NULL, &c, &in, qd), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_hold_avoid_rates(NULL, &c, &in), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_hold_avoid_rates(qd, &c, NULL), FFM_FAULT_NULL_ARG);
}

/* On the target, at rest: nothing to do, so no torque; moving on the target: the rate loop brakes, against
 * the motion. Leaves in at the target, at rest. */
static void check_on_target_commands_nothing(ffm_baseline *c, ffm_baseline_input *in)
{
    double torque[NJ];
    int j;
    memcpy(in->target_pos, in->ee_pos, sizeof in->target_pos);
    memcpy(in->target_quat, in->ee_quat, sizeof in->target_quat);
    assert_int_equal(ffm_baseline_act(torque, c, in), 0);
    for (j = 0; j < NJ; j++) assert_float_equal(torque[j], 0.0, 1e-12);
    in->joint_vel[1] = 0.1;
    assert_int_equal(ffm_baseline_act(torque, c, in), 0);
    assert_true(torque[1] < 0.0);
    in->joint_vel[1] = 0.0;
}

static void test_resolved_rate_on_target_at_rest_commands_nothing(void **unused)
{
    ffm_baseline c;
    ffm_baseline_input in = paper_start();
    (void)unused;
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_RESOLVED_RATE, ffm_robot_model_urdf()), 0);
    check_on_target_commands_nothing(&c, &in);
}

static void test_hold_avoid_on_target_at_rest_commands_nothing(void **unused)
{
    ffm_baseline c;
    ffm_baseline_input in = paper_start();
    double torque[NJ], far[NJ];
    int j, differs = 0;
    (void)unused;
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf()), 0);
    check_on_target_commands_nothing(&c, &in);
    /* the paper's start toward the paper's target, the obstacle far away, then right beside the forearm:
     * the dampers change the command */
    in = paper_start();
    assert_int_equal(ffm_baseline_act(far, &c, &in), 0);
    in.obstacle_pos[0] = 0.0;       /* 0.15 m beside link 3: with the assumed 0.2 m they overlap, it must back off */
    in.obstacle_pos[1] = 0.15;
    in.obstacle_pos[2] = 1.3;
    assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
    for (j = 0; j < NJ; j++) differs |= fabs(torque[j] - far[j]) > 1e-6;
    assert_true(differs);
    /* the measured obstacle is checked like every other field */
    in.obstacle_pos[1] = 11.0;
    assert_true(ffm_baseline_act(torque, &c, &in) & FFM_FAULT_INPUT_RANGE);
    assert_zero(torque);
}

/* cmocka's assert_float_equal compares in float: in double, with the tolerance stated */
#define assert_near(a, b, tol) assert_true(fabs((a) - (b)) <= (tol))

/* ---- clearances (ffm_clearance.c; tests/baselines/test_parity.py holds them to the simulator's) ---- */

static void test_clearances_of_the_straight_arm_by_hand(void **unused)
{
    /* q = 0: the arm straight up the base's z axis; the URDF's capsules then span z = 0.375-0.625 (link 1,
     * r 0.06), 0.625-0.825 (2), 0.825-1.575 (3), 1.575-1.775 (4), 1.775-2.525 (5), 2.525-2.725 (6, r 0.05),
     * on top of the base's 0.75 m cube centred at the origin */
    static const double origin[3] = {0, 0, 0}, q0[NJ] = {0, 0, 0, 0, 0, 0};
    const ffm_robot_model *m = ffm_robot_model_urdf();
    double ob[FFM_NUM_BODIES], sp[FFM_NUM_SELF_PAIRS], self_min = INFINITY;
    const double beside_link3[3] = {0.27, 0.0, 1.3}, off_the_base[3] = {1.0, 0.0, 0.0}, in_the_base[3] = {0.1, 0.0, 0.0};
    int i;
    (void)unused;
    assert_int_equal(ffm_clearance_at(ob, sp, m, origin, identity_quat, q0, beside_link3, 0.2), 0);
    assert_near(ob[3], 0.27 - 0.06 - 0.2, 1e-12);            /* sphere to the capsule's axis, less both radii */
    assert_near(ob[6], sqrt(0.27 * 0.27 + 1.225 * 1.225) - 0.05 - 0.2, 1e-12);   /* to link 6's lower end */
    for (i = 0; i < FFM_NUM_SELF_PAIRS; i++) self_min = fmin(self_min, sp[i]);
    assert_near(sp[0], 0.625 - 0.375 - 0.06, 1e-9);          /* pair (0, 2): link 2 above the cube's top */
    assert_near(self_min, 0.825 - 0.625 - 0.12, 1e-12);      /* pair (1, 3), across link 2 */
    assert_int_equal(ffm_clearance_at(ob, sp, m, origin, identity_quat, q0, off_the_base, 0.2), 0);
    assert_near(ob[0], 1.0 - 0.375 - 0.2, 1e-12);
    assert_int_equal(ffm_clearance_at(ob, sp, m, origin, identity_quat, q0, in_the_base, 0.1), 0);
    assert_near(ob[0], -0.1, 1e-12);                         /* inside the box: from its surface, 0 */
    assert_int_equal(ffm_clearance_at(ob, sp, m, origin, identity_quat, q0, beside_link3, 0.3), 0);
    assert_near(ob[3], 0.27 - 0.06 - 0.3, 1e-12);                   /* overlapping: negative, by the depth */
    assert_int_equal(ffm_clearance_at(NULL, sp, m, origin, identity_quat, q0, in_the_base, 0.1), -1);
}

/* The clearances follow the model's self_pair list (generated from the simulator's; test_parity.py holds the two
 * equal): permuted pairs permute the values, a pair naming no two bodies of the chain reads as a collision. */
static void test_self_clearances_follow_the_models_pair_list(void **unused)
{
    static const double origin[3] = {0, 0, 0}, q[NJ] = {0.3, 1.1, -0.4, 2.2, 0.7, -1.3}, far[3] = {9.0, 0.0, 0.0};
    const ffm_robot_model *m = ffm_robot_model_urdf();
    ffm_robot_model swapped = *m, broken = *m;
    double ob[FFM_NUM_BODIES], sp[FFM_NUM_SELF_PAIRS], sp_swapped[FFM_NUM_SELF_PAIRS];
    int a = -7, b = -7, k;
    (void)unused;
    assert_int_equal(ffm_robot_model_self_pair(m, 0, &a, &b), 0);
    assert_true(a == 0 && b == 2);
    for (k = 0; k < FFM_NUM_SELF_PAIRS; k++) {
        assert_int_equal(ffm_robot_model_self_pair(m, k, &a, &b), 0);
        assert_true(0 <= a && a < b && b < FFM_NUM_BODIES);
    }
    a = b = -7;
    assert_int_equal(ffm_robot_model_self_pair(m, -1, &a, &b), -1);
    assert_int_equal(ffm_robot_model_self_pair(m, FFM_NUM_SELF_PAIRS, &a, &b), -1);
    assert_int_equal(ffm_robot_model_self_pair(NULL, 0, &a, &b), -1);
    assert_int_equal(ffm_robot_model_self_pair(m, 0, NULL, &b), -1);
    assert_int_equal(ffm_robot_model_self_pair(m, 0, &a, NULL), -1);
    assert_true(a == -7 && b == -7);

    swapped.self_pair[0][0] = m->self_pair[FFM_NUM_SELF_PAIRS - 1][0];
    swapped.self_pair[0][1] = m->self_pair[FFM_NUM_SELF_PAIRS - 1][1];
    swapped.self_pair[FFM_NUM_SELF_PAIRS - 1][0] = m->self_pair[0][0];
    swapped.self_pair[FFM_NUM_SELF_PAIRS - 1][1] = m->self_pair[0][1];
    assert_int_equal(ffm_clearance_at(ob, sp, m, origin, identity_quat, q, far, 0.1), 0);
    assert_int_equal(ffm_clearance_at(ob, sp_swapped, &swapped, origin, identity_quat, q, far, 0.1), 0);
    assert_true(sp[0] != sp[FFM_NUM_SELF_PAIRS - 1]);
    assert_true(sp_swapped[0] == sp[FFM_NUM_SELF_PAIRS - 1] && sp_swapped[FFM_NUM_SELF_PAIRS - 1] == sp[0]);
    for (k = 1; k < FFM_NUM_SELF_PAIRS - 1; k++) assert_true(sp_swapped[k] == sp[k]);

    broken.self_pair[3][0] = 4;   /* b < a */
    broken.self_pair[3][1] = 2;
    broken.self_pair[5][0] = -1;
    broken.self_pair[7][1] = FFM_NUM_BODIES;
    broken.self_pair[9][0] = broken.self_pair[9][1] = 3;
    assert_int_equal(ffm_clearance_at(ob, sp_swapped, &broken, origin, identity_quat, q, far, 0.1), 0);
    for (k = 0; k < FFM_NUM_SELF_PAIRS; k++)
        if (k == 3 || k == 5 || k == 7 || k == 9)
            assert_true(isinf(sp_swapped[k]) && sp_swapped[k] < 0.0);
        else
            assert_true(sp_swapped[k] == sp[k]);
}

/* ---- inverse kinematics and pd-ik ---- */

static void test_ik_converges_on_reachable_targets(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    uint64_t s = 29;
    int k, j;
    (void)unused;
    for (k = 0; k < 30; k++) {
        ffm_baseline_input in = random_input(&s);   /* the target: where q_true puts the TCP */
        double q_true[NJ], seed[NJ], q[NJ], p[3], quat[4], res, dot;
        int its = 0;
        for (j = 0; j < NJ; j++) {
            q_true[j] = in.joint_pos[j];
            seed[j] = q_true[j] + uniform(&s, -0.3, 0.3);
        }
        ffm_kin_tcp_pose(p, quat, m, in.base_pos, in.base_quat, q_true);
        res = ffm_ik_solve(q, &its, m, in.base_pos, in.base_quat, p, quat, seed, 200, 1e-10);
        assert_true(res < 1e-9);
        assert_true(its < 200);
        ffm_kin_tcp_pose(in.target_pos, in.target_quat, m, in.base_pos, in.base_quat, q);
        for (j = 0; j < 3; j++) assert_float_equal(in.target_pos[j], p[j], 1e-9);
        dot = fabs(quat[0] * in.target_quat[0] + quat[1] * in.target_quat[1] + quat[2] * in.target_quat[2] +
                   quat[3] * in.target_quat[3]);
        assert_true(dot > 1.0 - 1e-12);
    }
}

static void test_ik_from_the_papers_start_finds_the_reachability_solution(void **unused)
{
    /* docs/physics.md: the fastest collision-free IK solution is q = (0, -0.24, 0, 0.98, 0.96, -0.13) rad */
    const double expected[NJ] = {0, -0.24, 0, 0.98, 0.96, -0.13};
    const double zero[3] = {0, 0, 0}, q0[NJ] = {0};
    double q[NJ];
    int its = 0, j;
    (void)unused;
    assert_true(ffm_ik_solve(q, &its, ffm_robot_model_urdf(), zero, identity_quat, paper_target_pos, paper_target_quat, q0,
                             200, 1e-10) < 1e-10);
    for (j = 0; j < NJ; j++) assert_float_equal(q[j], expected[j], 0.01);
    /* an unreachable target (5 m away): bounded work, the closest pose found, a residual that says so */
    {
        const double far[3] = {5, 0, 0};
        double r = ffm_ik_solve(q, &its, ffm_robot_model_urdf(), zero, identity_quat, far, paper_target_quat, q0, 200, 1e-10);
        assert_int_equal(its, 200);
        assert_true(r > 2.0 && isfinite(r));
    }
}

static void test_pd_ik_solves_its_goal_once_per_episode(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    ffm_baseline c;
    ffm_baseline_input in = paper_start();
    double torque[NJ], goal[NJ];
    int j;
    (void)unused;
    assert_int_equal(ffm_baseline_init(&c, FFM_CONTROLLER_PD_IK, m), 0);
    assert_int_equal(c.have_goal, 0);
    assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
    assert_int_equal(c.goals_solved, 1);
    assert_true(c.ik_residual < 1e-9);
    memcpy(goal, c.q_goal, sizeof goal);
    /* first tick at rest: a push toward the goal on the joints that have to move, and within the bounds */
    assert_true(torque[1] < 0.0 && torque[3] > 0.0 && torque[4] > 0.0);
    for (j = 0; j < NJ; j++) {
        assert_true(c.kp[j] > 0.0 && c.kd[j] > 0.0);
        assert_float_equal(c.kd[j] / c.kp[j], 2.0 * c.pd.zeta / c.pd.wn, 1e-12);
    }
    /* Sampled at 25 ms, the rate term is stable only while kd dt / I < 2; keep it near the continuous loop
     * (< 0.1) at both ends of the motion, whose inertias differ 200-fold on joint 1 (straight vs bent arm). */
    {
        const double zero[3] = {0, 0, 0};
        const double *ends[2];
        int e;
        ends[0] = in.joint_pos;   /* the paper's start: the arm straight up */
        ends[1] = c.q_goal;
        for (e = 0; e < 2; e++) {
            ffm_fk fk;
            ffm_free_floating_dyn d;
            ffm_forward_kinematics(&fk, m, zero, identity_quat, ends[e]);
            assert_int_equal(ffm_free_floating(&d, m, &fk), 0);
            for (j = 0; j < NJ; j++) {
                assert_true(c.kd[j] * 0.025 / d.h_fixed.m[j][j] < 0.1);
                assert_true(c.kd[j] * 0.025 / d.h_free.m[j][j] < 0.1);
            }
        }
    }
    /* the target moves within the episode: the goal does not (that is the baseline's point) */
    in.target_pos[0] = 0.9;
    assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
    assert_int_equal(c.goals_solved, 1);
    assert_memory_equal(goal, c.q_goal, sizeof goal);
    /* a new episode: solved again, for the new target */
    ffm_baseline_new_episode(&c);
    assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
    assert_int_equal(c.goals_solved, 2);
    assert_true(fabs(c.q_goal[1] - goal[1]) > 1e-3 || fabs(c.q_goal[3] - goal[3]) > 1e-3);
    /* at the goal, at rest: no torque (the error is wrapped: a whole turn of winding is no error) */
    for (j = 0; j < NJ; j++) in.joint_pos[j] = c.q_goal[j] + (j == 5 ? 2.0 * FFM_PI : 0.0);
    assert_int_equal(ffm_baseline_act(torque, &c, &in), 0);
    for (j = 0; j < NJ; j++) assert_float_equal(torque[j], 0.0, 1e-9);
}

static void test_names_and_identities(void **unused)
{
    ffm_baseline a, b;
    (void)unused;
    assert_int_equal(ffm_controller_from_name("mlp"), FFM_CONTROLLER_MLP);
    assert_int_equal(ffm_controller_from_name("pd-ik"), FFM_CONTROLLER_PD_IK);
    assert_int_equal(ffm_controller_from_name("resolved-rate"), FFM_CONTROLLER_RESOLVED_RATE);
    assert_int_equal(ffm_controller_from_name("hold-avoid"), FFM_CONTROLLER_HOLD_AVOID);
    assert_int_equal(ffm_controller_from_name("lqr"), -1);
    assert_int_equal(ffm_controller_from_name(NULL), -1);
    assert_null(ffm_controller_name(9));
    ffm_baseline_init(&a, FFM_CONTROLLER_PD_IK, ffm_robot_model_urdf());
    ffm_baseline_init(&b, FFM_CONTROLLER_RESOLVED_RATE, ffm_robot_model_urdf());
    assert_int_not_equal(ffm_baseline_identity(&a), ffm_baseline_identity(&b));
    {
        const uint32_t before = ffm_baseline_identity(&b);
        b.rr.kp_lin = 0.6;
        assert_int_not_equal(ffm_baseline_identity(&b), before);
    }
    assert_int_equal(ffm_baseline_size(), sizeof(ffm_baseline));
    {
        const uint32_t before = ffm_baseline_identity(&a);
        assert_int_equal(ffm_pd_ik_set_gains(&a, 0.8, 2.0), 0);
        assert_int_not_equal(ffm_baseline_identity(&a), before);
        assert_int_equal(ffm_pd_ik_set_gains(&a, NAN, 1.0), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_pd_ik_set_gains(&a, 1.0, 0.0), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_pd_ik_set_gains(NULL, 1.0, 1.0), FFM_FAULT_NULL_ARG);
        assert_true(a.pd.wn == 0.8 && a.pd.zeta == 2.0);
    }
    {
        /* hold-avoid: the assumed obstacle radius is in its identity; absurd radii are refused and change nothing */
        uint32_t before;
        ffm_baseline_init(&a, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf());
        before = ffm_baseline_identity(&a);
        assert_int_not_equal(before, ffm_baseline_identity(&b));
        assert_true(a.ha.obstacle_radius == 0.2);
        assert_int_equal(ffm_hold_avoid_set_obstacle_radius(&a, NAN), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_hold_avoid_set_obstacle_radius(&a, -0.01), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_hold_avoid_set_obstacle_radius(&a, 10.5), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_hold_avoid_set_obstacle_radius(NULL, 0.1), FFM_FAULT_NULL_ARG);
        assert_int_equal(ffm_baseline_identity(&a), before);
        assert_int_equal(ffm_hold_avoid_set_obstacle_radius(&a, 0.12), 0);
        assert_int_not_equal(ffm_baseline_identity(&a), before);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lu6_pivots_and_solves),
        cmocka_unit_test(test_quaternion_round_trip_and_rotation_error),
        cmocka_unit_test(test_fk_at_zero_is_the_papers_start),
        cmocka_unit_test(test_fixed_base_jacobian_matches_finite_differences),
        cmocka_unit_test(test_free_floating_inertia_is_symmetric_positive_and_below_the_fixed_base_one),
        cmocka_unit_test(test_generalized_jacobian_is_the_fixed_one_for_an_immovable_base),
        cmocka_unit_test(test_every_nonfinite_component_faults_with_zero_torque),
        cmocka_unit_test(test_non_unit_quaternions_fault),
        cmocka_unit_test(test_out_of_range_and_null_inputs_fault),
        cmocka_unit_test(test_torques_stay_within_the_bounds_on_random_states),
        cmocka_unit_test(test_resolved_rate_on_target_at_rest_commands_nothing),
        cmocka_unit_test(test_hold_avoid_on_target_at_rest_commands_nothing),
        cmocka_unit_test(test_clearances_of_the_straight_arm_by_hand),
        cmocka_unit_test(test_self_clearances_follow_the_models_pair_list),
        cmocka_unit_test(test_ik_converges_on_reachable_targets),
        cmocka_unit_test(test_ik_from_the_papers_start_finds_the_reachability_solution),
        cmocka_unit_test(test_pd_ik_solves_its_goal_once_per_episode),
        cmocka_unit_test(test_names_and_identities),
        cmocka_unit_test(test_hold_avoid_is_its_task_rates_executed),
        cmocka_unit_test(test_rate_execution_refuses_bad_references_and_states),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
