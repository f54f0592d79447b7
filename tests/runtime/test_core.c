/* cmocka tests of the runtime core: hand-computed forward pass, observation builder, guards, start-up checks. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "ffm_crc32.h"
#include "ffm_mlp.h"
#include "ffm_obs.h"
#include "ffm_policy.h"

/* ---- forward pass on weights small enough to compute by hand ---- */

static void test_linear_input_major(void **unused)
{
    /* w is input-major: w[i][j] joins input i to output j. out = b + x @ w. */
    const float x[3] = {1, 2, 3};
    const float w[3 * 2] = {1, 2, 3, 4, 5, 6};
    const float b[2] = {0.5f, -0.5f};
    float out[2];
    (void)unused;
    ffm_linear(out, x, w, b, 3, 2);
    assert_float_equal(out[0], 0.5f + 1 * 1 + 2 * 3 + 3 * 5, 0.0f); /* 22.5 */
    assert_float_equal(out[1], -0.5f + 1 * 2 + 2 * 4 + 3 * 6, 0.0f); /* 27.5 */
}

static void test_mlp_hand_computed(void **unused)
{
    /* obs (1, 2), mean (0, 1), std (1, 2) -> x = (1, 0.5)
     * h1 = relu(b1 + x @ w1) = relu((0 + 1 + 1, -0.5 - 1 + 0.5)) = (2, 0)      [relu clips -1]
     * h2 = relu(b2 + h1 @ w2) = relu((0 + 1 + 0, 1 - 2 + 0)) = (1, 0)           [relu clips -1]
     * a  = tanh(b3 + h2 @ w3) = tanh(0.25 + 0.25) = tanh(0.5) = 0.46211715726   */
    static const float mean[2] = {0, 1}, std[2] = {1, 2};
    static const float w1[4] = {1, -1, 2, 1}, b1[2] = {0, -0.5f};
    static const float w2[4] = {0.5f, -1, 3, 3}, b2[2] = {0, 1};
    static const float w3[2] = {0.25f, 7}, b3[1] = {0.25f};
    static const float scale[1] = {1};
    const ffm_mlp m = {2, 2, 2, 1, mean, std, w1, b1, w2, b2, w3, b3, scale};
    const float obs[2] = {1, 2};
    ffm_mlp_workspace ws;
    float a[1];
    (void)unused;
    assert_int_equal(ffm_mlp_forward(a, &m, obs, &ws), 0);
    assert_float_equal(ws.x[1], 0.5f, 0.0f);
    assert_float_equal(ws.h1[0], 2.0f, 0.0f);
    assert_float_equal(ws.h1[1], 0.0f, 0.0f);
    assert_float_equal(ws.h2[0], 1.0f, 0.0f);
    assert_float_equal(ws.h2[1], 0.0f, 0.0f);
    assert_float_equal(a[0], 0.46211715726f, 1e-7f);
}

static void test_mlp_rejects_bad_shape_and_null(void **unused)
{
    static const float z[1] = {0}, one[1] = {1};
    ffm_mlp m = {FFM_MLP_MAX_IN + 1, 1, 1, 1, z, one, z, z, z, z, z, z, one};
    ffm_mlp_workspace ws;
    float a[1] = {42}, obs[FFM_MLP_MAX_IN + 1] = {0};
    (void)unused;
    assert_int_equal(ffm_mlp_forward(a, &m, obs, &ws), FFM_FAULT_POLICY_SHAPE);
    m.n_in = 1;
    m.w2 = NULL;
    assert_int_equal(ffm_mlp_forward(a, &m, obs, &ws), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_mlp_forward(a, &m, NULL, &ws), FFM_FAULT_NULL_ARG);
    assert_float_equal(a[0], 42.0f, 0.0f); /* untouched */
}

/* ---- observation builder ---- */

static ffm_state scenario_state(void)
{
    /* The paper's scenario at t = 0 (SPEC section 4): arm straight up, EE at (0, 0, 2.675). */
    ffm_state s;
    memset(&s, 0, sizeof s);
    s.ee_pos[2] = 2.675;
    s.ee_quat[0] = 1.0;
    s.target_pos[0] = 0.8;
    s.target_pos[2] = 1.6;
    s.target_quat[0] = 0.70710678118654752;
    s.target_quat[2] = 0.70710678118654752;
    s.obstacle_pos[0] = 1.5;
    s.obstacle_pos[2] = 1.0;
    return s;
}

static void test_obs_layout_table(void **unused)
{
    char buf[512];
    size_t n;
    (void)unused;
    assert_int_equal(FFM_OBS_DIM, 43);
    assert_int_equal(ffm_obs_dim(), 43);
    assert_int_equal(sizeof(ffm_state), 41 * sizeof(double)); /* ffm-act --state relies on no padding */
    assert_int_equal(FFM_OBS_OFF_joint_pos, 0);
    assert_int_equal(FFM_OBS_OFF_ee_quat, 15);
    assert_int_equal(FFM_OBS_OFF_target_quat, 28);
    assert_int_equal(FFM_OBS_OFF_obstacle_pos, 38);
    assert_int_equal(FFM_OBS_OFF_d, 41);
    assert_int_equal(FFM_OBS_OFF_theta, 42);
    assert_string_equal(ffm_obs_field_name(0), "joint_pos");
    assert_string_equal(ffm_obs_field_name(FFM_OBS_NFIELDS - 1), "theta");
    assert_null(ffm_obs_field_name(FFM_OBS_NFIELDS));
    assert_int_equal(ffm_obs_field_state_offset(FFM_OBS_FIELD_ee_quat), offsetof(ffm_state, ee_quat));
    assert_int_equal(ffm_obs_field_state_offset(FFM_OBS_FIELD_d), -1);
    n = ffm_obs_layout_string(buf, sizeof buf);
    assert_true(n < sizeof buf);
    assert_int_equal(strlen(buf), n);
    assert_non_null(strstr(buf, "ffm-obs/v2;joint_pos[6]wrapped;joint_vel[6];"));
    /* truncated output stays terminated and reports the needed length */
    assert_int_equal(ffm_obs_layout_string(buf, 8), n);
    assert_int_equal(strlen(buf), 7);
}

static void test_obs_scenario_values(void **unused)
{
    ffm_state s = scenario_state();
    float o[FFM_OBS_DIM];
    (void)unused;
    assert_int_equal(ffm_obs_build(o, &s), 0);
    assert_float_equal(o[FFM_OBS_OFF_ee_pos + 2], 2.675f, 0.0f);
    assert_float_equal(o[FFM_OBS_OFF_obstacle_pos], 1.5f, 0.0f);
    /* d = |(0.8, 0, -1.075)| = 1.34000933 m; theta = 2 acos(0.7071) = 90 deg */
    assert_float_equal(o[FFM_OBS_OFF_d], (float)sqrt(0.64 + 1.075 * 1.075), 1e-7f);
    assert_float_equal(o[FFM_OBS_OFF_theta], (float)(FFM_PI / 2), 1e-6f);
}

static void test_obs_quaternion_sign_and_norm(void **unused)
{
    ffm_state s = scenario_state(), t;
    float o1[FFM_OBS_DIM], o2[FFM_OBS_DIM];
    int k;
    (void)unused;
    /* -q is the same rotation as q: the observation must be byte-identical */
    s.ee_quat[0] = 0.5; s.ee_quat[1] = -0.5; s.ee_quat[2] = 0.5; s.ee_quat[3] = 0.5;
    t = s;
    for (k = 0; k < 4; k++) t.ee_quat[k] = -s.ee_quat[k];
    assert_int_equal(ffm_obs_build(o1, &s), 0);
    assert_int_equal(ffm_obs_build(o2, &t), 0);
    assert_memory_equal(o1, o2, sizeof o1);
    assert_true(o1[FFM_OBS_OFF_ee_quat] > 0.0f);
    /* w == 0: the first non-zero component is made positive; -0.0 comes out as +0.0 */
    s.ee_quat[0] = -0.0; s.ee_quat[1] = 0.0; s.ee_quat[2] = -0.6; s.ee_quat[3] = 0.8;
    assert_int_equal(ffm_obs_build(o1, &s), 0);
    assert_float_equal(o1[FFM_OBS_OFF_ee_quat + 2], 0.6f, 1e-7f);
    assert_float_equal(o1[FFM_OBS_OFF_ee_quat + 3], -0.8f, 1e-7f);
    assert_false(signbit(o1[FFM_OBS_OFF_ee_quat]));
    assert_false(signbit(o1[FFM_OBS_OFF_ee_quat + 1]));
    /* slightly off-unit quaternions are normalized, not flagged */
    s = scenario_state();
    s.target_quat[0] = 0.75; s.target_quat[2] = 0.75; /* norm 1.06 */
    assert_int_equal(ffm_obs_build(o1, &s), 0);
    assert_float_equal(o1[FFM_OBS_OFF_target_quat], 0.70710678f, 1e-7f);
    /* theta: q vs -q is zero rotation; opposite axes give pi */
    s = scenario_state();
    for (k = 0; k < 4; k++) s.target_quat[k] = -s.ee_quat[k];
    assert_int_equal(ffm_obs_build(o1, &s), 0);
    assert_float_equal(o1[FFM_OBS_OFF_theta], 0.0f, 0.0f);
    s.target_quat[0] = 0.0; s.target_quat[1] = 1.0;
    assert_int_equal(ffm_obs_build(o1, &s), 0);
    assert_float_equal(o1[FFM_OBS_OFF_theta], (float)FFM_PI, 1e-6f);
}

static void test_obs_batch_matches_single(void **unused)
{
    ffm_state s[3];
    float ob[3 * FFM_OBS_DIM], o[FFM_OBS_DIM];
    uint32_t f[3];
    int i;
    (void)unused;
    for (i = 0; i < 3; i++) {
        s[i] = scenario_state();
        s[i].joint_pos[i] = 0.1 * (i + 1);
    }
    s[1].joint_vel[0] = NAN;
    assert_int_equal(ffm_obs_build_batch(ob, s, 3, f), FFM_FAULT_INPUT_NONFINITE);
    assert_int_equal(f[0], 0);
    assert_int_equal(f[1], FFM_FAULT_INPUT_NONFINITE);
    assert_int_equal(f[2], 0);
    for (i = 0; i < 3; i++) {
        ffm_obs_build(o, &s[i]);
        assert_memory_equal(o, ob + i * FFM_OBS_DIM, sizeof o);
    }
    assert_int_equal(ffm_obs_build_batch(NULL, s, 3, f), FFM_FAULT_NULL_ARG);
}

/* ---- guards: every corrupt input gives the safe action and a fault flag ---- */

static ffm_runtime rt; /* tests are single-threaded; the core itself has no globals */

static int setup_runtime(void **unused)
{
    (void)unused;
    return ffm_runtime_init(&rt, ffm_policy_compiled()) == 0 ? 0 : -1;
}

static void assert_safe(const float *torque)
{
    int i;
    for (i = 0; i < FFM_ACT_DIM; i++) assert_true(torque[i] == 0.0f);
}

static void test_nominal_action(void **unused)
{
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM], o[FFM_OBS_DIM], t2[FFM_ACT_DIM];
    int i, nonzero = 0;
    (void)unused;
    assert_int_equal(ffm_act(t, &rt, &s), 0);
    for (i = 0; i < FFM_ACT_DIM; i++) {
        const float bound = i < 3 ? 6.0f : 3.0f;
        assert_true(isfinite(t[i]) && fabsf(t[i]) <= bound);
        nonzero += t[i] != 0.0f;
    }
    assert_true(nonzero > 0);
    /* the observation path gives the same torques as the state path */
    ffm_obs_build(o, &s);
    assert_int_equal(ffm_act_obs(t2, &rt, o), 0);
    assert_memory_equal(t, t2, sizeof t);
}

static void check_guard(double value, uint32_t expect)
{
    /* poison each component of each field in turn */
    int f, k;
    for (f = 0; f < FFM_OBS_NFIELDS; f++) {
        int off = ffm_obs_field_state_offset(f);
        if (off < 0) continue;
        for (k = 0; k < ffm_obs_field_size(f); k++) {
            ffm_state s = scenario_state();
            float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
            uint32_t faults;
            ((double *)(void *)((char *)&s + off))[k] = value;
            faults = ffm_act(t, &rt, &s);
            if (!(faults & expect)) print_error("field %s[%d] = %g: faults 0x%x\n", ffm_obs_field_name(f), k, value, faults);
            assert_true(faults & expect);
            assert_safe(t);
        }
    }
}

static void test_guard_nan(void **unused) { (void)unused; check_guard(NAN, FFM_FAULT_INPUT_NONFINITE); }
static void test_guard_inf(void **unused) { (void)unused; check_guard(INFINITY, FFM_FAULT_INPUT_NONFINITE); check_guard(-INFINITY, FFM_FAULT_INPUT_NONFINITE); }
static void test_guard_huge(void **unused) { (void)unused; check_guard(1e300, FFM_FAULT_INPUT_RANGE); check_guard(-1e30, FFM_FAULT_INPUT_RANGE); }

static void test_guard_range_edges(void **unused)
{
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM];
    (void)unused;
    s.joint_vel[3] = 20.0; /* at the bound: fine */
    assert_int_equal(ffm_act(t, &rt, &s), 0);
    s.joint_vel[3] = 20.001; /* just past it: fault */
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_INPUT_RANGE);
    assert_safe(t);
}

static void test_guard_quaternion(void **unused)
{
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM], o[FFM_OBS_DIM];
    int k;
    (void)unused;
    memset(s.ee_quat, 0, sizeof s.ee_quat); /* a zero quaternion is no rotation at all */
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_INPUT_QUAT);
    assert_safe(t);
    /* the builder still writes a finite, unit observation for training */
    assert_int_equal(ffm_obs_build(o, &s), FFM_FAULT_INPUT_QUAT);
    assert_float_equal(o[FFM_OBS_OFF_ee_quat], 1.0f, 0.0f);
    s = scenario_state();
    s.target_quat[0] = 0.5; s.target_quat[2] = 0.5; /* norm 0.71 */
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_INPUT_QUAT);
    assert_safe(t);
    /* poisoned state: the built observation is finite anyway */
    s = scenario_state();
    s.ee_pos[0] = NAN; s.joint_pos[0] = 1e300; s.target_quat[1] = INFINITY;
    ffm_obs_build(o, &s);
    for (k = 0; k < FFM_OBS_DIM; k++) assert_true(isfinite(o[k]));
}

static void test_guard_observation_vector(void **unused)
{
    ffm_state s = scenario_state();
    float o[FFM_OBS_DIM], t[FFM_ACT_DIM];
    (void)unused;
    ffm_obs_build(o, &s);
    o[5] = NAN;
    assert_int_equal(ffm_act_obs(t, &rt, o), FFM_FAULT_INPUT_NONFINITE);
    assert_safe(t);
    ffm_obs_build(o, &s);
    o[FFM_OBS_OFF_d] = 3e38f;
    assert_int_equal(ffm_act_obs(t, &rt, o), FFM_FAULT_INPUT_RANGE);
    assert_safe(t);
    ffm_obs_build(o, &s);
    o[FFM_OBS_OFF_ee_quat] = 0.2f;
    assert_int_equal(ffm_act_obs(t, &rt, o), FFM_FAULT_INPUT_QUAT);
    assert_safe(t);
}

static void test_guard_null(void **unused)
{
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
    ffm_runtime fresh;
    (void)unused;
    assert_int_equal(ffm_act(t, &rt, NULL), FFM_FAULT_NULL_ARG);
    assert_safe(t);
    assert_true(ffm_act(NULL, &rt, &s) & FFM_FAULT_NULL_ARG);
    assert_true(ffm_act(t, NULL, &s) & FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_runtime_init(&fresh, NULL), FFM_FAULT_NULL_ARG);
    t[0] = 1;
    assert_true(ffm_act(t, &fresh, &s) != 0); /* a runtime whose init failed never commands torque */
    assert_safe(t);
    assert_int_equal(ffm_runtime_init(NULL, ffm_policy_compiled()), FFM_FAULT_NULL_ARG);
}

/* ---- start-up checks of the policy ---- */

static float w2_copy[FFM_HIDDEN1 * FFM_HIDDEN2];

static void test_checksum_mismatch(void **unused)
{
    ffm_policy p = *ffm_policy_compiled();
    ffm_runtime r;
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM];
    uint32_t bits;
    (void)unused;
    assert_int_equal(ffm_policy_check(&p), 0);
    /* one flipped bit in one weight */
    memcpy(w2_copy, p.mlp.w2, sizeof w2_copy);
    memcpy(&bits, &w2_copy[12345], sizeof bits);
    bits ^= 1u << 7;
    memcpy(&w2_copy[12345], &bits, sizeof bits);
    p.mlp.w2 = w2_copy;
    assert_int_equal(ffm_runtime_init(&r, &p), FFM_FAULT_POLICY_CRC);
    assert_int_equal(ffm_act(t, &r, &s), FFM_FAULT_POLICY_CRC);
    assert_safe(t);
    /* a header whose recorded checksum is wrong */
    p = *ffm_policy_compiled();
    p.crc32 ^= 0x00010000u;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_CRC);
    /* CRC-32 itself: the standard check value */
    assert_int_equal(ffm_crc32_bytes(0, (const unsigned char *)"123456789", 9), 0xCBF43926u);
}

static void test_layout_mismatch(void **unused)
{
    ffm_policy p = *ffm_policy_compiled();
    (void)unused;
    assert_int_equal(p.layout_hash, ffm_obs_layout_hash());
    p.layout_hash ^= 1u;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_LAYOUT);
    p = *ffm_policy_compiled();
    p.layout_version += 1;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_LAYOUT);
    p = *ffm_policy_compiled();
    p.mlp.n_h1 = 399;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_SHAPE);
}

/* What the outputs command is part of the header: a kind the core does not know is refused, and a joint-rate
 * policy's CRC covers its kind, so flipping a torque header into a rate one (or back) fails the CRC. */
static void test_action_kind(void **unused)
{
    ffm_policy p = *ffm_policy_compiled();
    uint32_t torque_crc, rate_crc, residual_crc;
    const unsigned char le[4] = {1u, 0u, 0u, 0u}, le2[4] = {2u, 0u, 0u, 0u};
    (void)unused;
    assert_true(p.action == FFM_ACTION_TORQUE || p.action == FFM_ACTION_JOINT_RATE ||
                p.action == FFM_ACTION_JOINT_RATE_RESIDUAL);
    assert_int_equal(ffm_policy_check(&p), 0);
    p.action = 3;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_SHAPE);
    p.action = -1;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_SHAPE);
    /* the arrays' CRC alone is the torque kind's; the joint-rate kind's continues it over 4 little-endian bytes */
    p.action = FFM_ACTION_TORQUE;
    torque_crc = ffm_policy_crc32(&p);
    p.action = FFM_ACTION_JOINT_RATE;
    rate_crc = ffm_policy_crc32(&p);
    assert_int_equal(rate_crc, ffm_crc32_bytes(torque_crc, le, sizeof le));
    p.action = FFM_ACTION_JOINT_RATE_RESIDUAL;
    residual_crc = ffm_policy_crc32(&p);
    assert_int_equal(residual_crc, ffm_crc32_bytes(torque_crc, le2, sizeof le2));
    p.crc32 = residual_crc;                           /* a consistent residual header passes the core's checks */
    assert_int_equal(ffm_policy_check(&p), 0);
    /* the kind flipped, the CRC the header's: refused either way */
    p = *ffm_policy_compiled();
    p.action = p.action == FFM_ACTION_TORQUE ? FFM_ACTION_JOINT_RATE : FFM_ACTION_TORQUE;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_CRC);
    p.crc32 = ffm_policy_crc32(&p);                  /* a consistent header of the other kind passes */
    assert_int_equal(ffm_policy_check(&p), 0);
}

static float w3_nan[FFM_HIDDEN2 * FFM_ACT_DIM];

static void test_output_guard(void **unused)
{
    /* Corrupt weights with a consistent CRC still must not reach the joints as NaN. */
    ffm_policy p = *ffm_policy_compiled();
    ffm_runtime r;
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
    int i;
    (void)unused;
    memcpy(w3_nan, p.mlp.w3, sizeof w3_nan);
    for (i = 0; i < FFM_HIDDEN2 * FFM_ACT_DIM; i++) w3_nan[i] = NAN;
    p.mlp.w3 = w3_nan;
    p.crc32 = ffm_policy_crc32(&p);
    assert_int_equal(ffm_runtime_init(&r, &p), 0);
    assert_int_equal(ffm_act(t, &r, &s), FFM_FAULT_OUTPUT_NONFINITE);
    assert_safe(t);
}

static void test_reentrant(void **unused)
{
    /* Two runtimes interleaved give the same torques as one alone: no hidden shared state. */
    ffm_runtime a, b;
    ffm_state s1 = scenario_state(), s2 = scenario_state();
    float ta[FFM_ACT_DIM], tb[FFM_ACT_DIM], ref1[FFM_ACT_DIM], ref2[FFM_ACT_DIM];
    (void)unused;
    s2.joint_pos[1] = 0.7;
    assert_int_equal(ffm_runtime_init(&a, ffm_policy_compiled()), 0);
    assert_int_equal(ffm_runtime_init(&b, ffm_policy_compiled()), 0);
    ffm_act(ref1, &a, &s1);
    ffm_act(ref2, &a, &s2);
    ffm_act(ta, &a, &s1);
    ffm_act(tb, &b, &s2);
    assert_memory_equal(ta, ref1, sizeof ta);
    assert_memory_equal(tb, ref2, sizeof tb);
    assert_memory_not_equal(ref1, ref2, sizeof ref1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_linear_input_major),
        cmocka_unit_test(test_mlp_hand_computed),
        cmocka_unit_test(test_mlp_rejects_bad_shape_and_null),
        cmocka_unit_test(test_obs_layout_table),
        cmocka_unit_test(test_obs_scenario_values),
        cmocka_unit_test(test_obs_quaternion_sign_and_norm),
        cmocka_unit_test(test_obs_batch_matches_single),
        cmocka_unit_test(test_nominal_action),
        cmocka_unit_test(test_guard_nan),
        cmocka_unit_test(test_guard_inf),
        cmocka_unit_test(test_guard_huge),
        cmocka_unit_test(test_guard_range_edges),
        cmocka_unit_test(test_guard_quaternion),
        cmocka_unit_test(test_guard_observation_vector),
        cmocka_unit_test(test_guard_null),
        cmocka_unit_test(test_checksum_mismatch),
        cmocka_unit_test(test_layout_mismatch),
        cmocka_unit_test(test_action_kind),
        cmocka_unit_test(test_output_guard),
        cmocka_unit_test(test_reentrant),
    };
    return cmocka_run_group_tests_name("runtime core", tests, setup_runtime, NULL);
}
