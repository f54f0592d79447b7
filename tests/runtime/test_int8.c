/* cmocka tests of the int8 build (runtime/README.md, "int8"): its kernels against exact hand and fp64
 * references, and the start-up checks that refuse a corrupt or mismatched int8 policy. Linked with the
 * shipped checkpoint's int8 header (build/gen/default_policy_int8.h). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "ffm_mlp_q8.h"
#include "ffm_policy.h"

static ffm_state scenario_state(void)
{
    ffm_state s;
    memset(&s, 0, sizeof s);
    s.ee_pos[2] = 2.675;
    s.ee_quat[0] = 1.0;
    s.target_pos[0] = 0.8; s.target_pos[2] = 1.6;
    s.target_quat[0] = 0.7071; s.target_quat[2] = 0.7071;
    s.obstacle_pos[0] = 1.5; s.obstacle_pos[2] = 1.0;
    return s;
}

static void assert_safe(const float *t)
{
    int j;
    for (j = 0; j < FFM_ACT_DIM; j++) assert_true(t[j] == 0.0f);
}

/* ---- kernels ---- */

static void test_quantize_relu(void **unused)
{
    const float x[5] = {0.0f, 1.0f, 2.0f, 0.5f * (2.0f / 255.0f), 0.49f * (2.0f / 255.0f)};
    const float zero[3] = {0, 0, 0};
    float inf_x[2];
    int16_t q[5];
    float sx;
    (void)unused;
    ffm_q8_quantize_relu(q, &sx, x, 5);
    assert_true(sx == 2.0f / 255.0f);
    assert_int_equal(q[0], 0);
    assert_int_equal(q[1], 128);   /* 127.5 rounds half up */
    assert_int_equal(q[2], 255);   /* the max is the top code */
    assert_int_equal(q[3], 1);     /* half a step rounds up */
    assert_int_equal(q[4], 0);     /* less than half does not */
    ffm_q8_quantize_relu(q, &sx, zero, 3);
    assert_true(sx == 0.0f);
    assert_int_equal(q[0] | q[1] | q[2], 0);
    inf_x[0] = INFINITY; inf_x[1] = 1.0f;
    ffm_q8_quantize_relu(q, &sx, inf_x, 2);
    assert_true(isinf(sx) != 0);   /* reported, so the forward pass can refuse it */
    assert_int_equal(q[0] | q[1], 0);
}

static void test_w8a8_exact(void **unused)
{
    /* n = 70 (two blocks of 32 and 6 left over), d = 3, extreme codes: the int32 sums are exact, and so
     * is their conversion to float (|sum| < 2^24); compared with the same sums in double. */
    static int16_t xq[70];
    static int8_t q[3 * 70];
    const float s[3] = {0.5f, 0.25f, 1e-3f}, b[3] = {1.0f, -2.0f, 0.0f};
    const float sx = 0.125f;
    float out[3];
    int i, j;
    (void)unused;
    for (i = 0; i < 70; i++) {
        xq[i] = (int16_t)((i * 37) % 256);
        for (j = 0; j < 3; j++) q[j * 70 + i] = (int8_t)(j == 0 ? 127 : (j == 1 ? -127 : ((i * 11) % 255) - 127));
    }
    ffm_q8_linear_w8a8(out, xq, sx, q, s, b, 70, 3);
    for (j = 0; j < 3; j++) {
        double sum = 0.0;
        for (i = 0; i < 70; i++) sum += (double)xq[i] * (double)q[j * 70 + i];
        /* the one rounding of the rescale: float(sum) * float(sx * s) + b, each step once rounded */
        assert_true(out[j] == (float)((float)sum * (sx * s[j])) + b[j]);
        assert_true(fabs((double)out[j] - (sum * (double)sx * (double)s[j] + (double)b[j])) <= 1e-6 * fabs(sum * sx * s[j]) + 1e-6);
    }
}

/* ---- the compiled-in int8 policy and its start-up checks ---- */

static int8_t w2q_copy[FFM_HIDDEN1 * FFM_HIDDEN2];
static float scale_copy[FFM_HIDDEN2];
static float bias_copy[FFM_HIDDEN2];
static float w1_huge[FFM_OBS_DIM * FFM_HIDDEN1];

static void test_int8_policy_flies(void **unused)
{
    static ffm_runtime rt;
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM];
    const ffm_policy *p = ffm_policy_compiled();
    int j, nonzero = 0;
    (void)unused;
    assert_int_equal(p->weights, FFM_WEIGHTS_INT8);
    assert_int_equal(p->q8.version, FFM_MLP_Q8_VERSION);
    assert_null(p->mlp.w2);
    assert_int_equal(ffm_runtime_init(&rt, p), 0);
    assert_int_equal(ffm_act(t, &rt, &s), 0);
    for (j = 0; j < FFM_ACT_DIM; j++) {
        assert_true(fabsf(t[j]) <= p->mlp.action_scale[j]);
        nonzero += t[j] != 0.0f;
    }
    assert_true(nonzero > 0);
    s.joint_vel[0] = 1e9;       /* the input guards are the same as fp32's */
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_INPUT_RANGE);
    assert_safe(t);
}

static void test_int8_corrupt_scale_refused(void **unused)
{
    const float bad[4] = {0.0f, -1e-3f, NAN, INFINITY};
    int k;
    (void)unused;
    for (k = 0; k < 4; k++) {   /* with a CRC that matches: the scale check itself must refuse */
        ffm_policy p = *ffm_policy_compiled();
        static ffm_runtime rt;
        ffm_state s = scenario_state();
        float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
        memcpy(scale_copy, p.q8.w2_scale, sizeof scale_copy);
        scale_copy[123] = bad[k];
        p.q8.w2_scale = scale_copy;
        p.crc32 = ffm_policy_crc32(&p);
        assert_int_equal(ffm_runtime_init(&rt, &p), FFM_FAULT_POLICY_SHAPE);
        assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_POLICY_SHAPE);
        assert_safe(t);
    }
    {   /* a non-finite bias beside the int8 layer */
        ffm_policy p = *ffm_policy_compiled();
        memcpy(bias_copy, p.mlp.b2, sizeof bias_copy);
        bias_copy[7] = NAN;
        p.mlp.b2 = bias_copy;
        p.crc32 = ffm_policy_crc32(&p);
        assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_SHAPE);
    }
}

static void test_int8_crc_covers_int8_weights(void **unused)
{
    ffm_policy p = *ffm_policy_compiled();
    (void)unused;
    memcpy(w2q_copy, p.q8.w2q, sizeof w2q_copy);
    w2q_copy[54321] = (int8_t)(w2q_copy[54321] ^ 0x10);
    p.q8.w2q = w2q_copy;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_CRC);
    p = *ffm_policy_compiled();
    memcpy(scale_copy, p.q8.w2_scale, sizeof scale_copy);
    scale_copy[0] *= 2.0f;      /* positive and finite, but not what was exported */
    p.q8.w2_scale = scale_copy;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_CRC);
}

static void test_int8_format_mismatch_refused(void **unused)
{
    ffm_policy p = *ffm_policy_compiled();
    static ffm_runtime rt;
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
    (void)unused;
    p.q8.version = FFM_MLP_Q8_VERSION + 1;          /* an int8 header of another version */
    assert_int_equal(ffm_runtime_init(&rt, &p), FFM_FAULT_POLICY_LAYOUT);
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_POLICY_LAYOUT);
    assert_safe(t);
    p = *ffm_policy_compiled();
    p.weights = 7;                                   /* a format this core does not know */
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_POLICY_LAYOUT);
    p = *ffm_policy_compiled();
    p.weights = FFM_WEIGHTS_FP32;                    /* int8 data read as fp32: w2 is NULL */
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_NULL_ARG);
    p = *ffm_policy_compiled();
    p.q8.w2q = NULL;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_NULL_ARG);
    p = *ffm_policy_compiled();
    p.q8.w2_scale = NULL;
    assert_int_equal(ffm_policy_check(&p), FFM_FAULT_NULL_ARG);
}

static void test_int8_nonfinite_layer1_refused(void **unused)
{
    /* layer 1 overflows (Inf - Inf = NaN in its sums): the ReLU would make the NaN a 0; the forward pass
     * refuses it instead */
    ffm_policy p = *ffm_policy_compiled();
    static ffm_runtime rt;
    ffm_state s = scenario_state();
    float t[FFM_ACT_DIM] = {1, 1, 1, 1, 1, 1};
    int i;
    (void)unused;
    for (i = 0; i < FFM_OBS_DIM * FFM_HIDDEN1; i++) w1_huge[i] = 3e38f;
    p.mlp.w1 = w1_huge;
    p.crc32 = ffm_policy_crc32(&p);
    assert_int_equal(ffm_runtime_init(&rt, &p), 0);
    assert_int_equal(ffm_act(t, &rt, &s), FFM_FAULT_OUTPUT_NONFINITE);
    assert_safe(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_quantize_relu),
        cmocka_unit_test(test_w8a8_exact),
        cmocka_unit_test(test_int8_policy_flies),
        cmocka_unit_test(test_int8_corrupt_scale_refused),
        cmocka_unit_test(test_int8_crc_covers_int8_weights),
        cmocka_unit_test(test_int8_format_mismatch_refused),
        cmocka_unit_test(test_int8_nonfinite_layer1_refused),
    };
    return cmocka_run_group_tests_name("runtime core, int8", tests, NULL, NULL);
}
