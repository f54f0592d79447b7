/* cmocka tests of the REACH -> HOLD hand-over rule (runtime/baselines/ffm_handover.h) that ffm-flight's mlp-hold
 * controller flies: both thresholds needed, inclusive, sticky until reset, bad thresholds refused, NaN keeps the
 * phase, NULL refused. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "ffm_handover.h"
#include "ffm_obs_layout.h"

/* The EE at distance d along x from the target and turned by theta (rad) about z from the target's orientation. */
static ffm_baseline_input at(double d, double theta)
{
    ffm_baseline_input in;
    memset(&in, 0, sizeof in);
    in.base_quat[0] = 1.0;
    in.target_pos[0] = 0.8;
    in.target_pos[2] = 1.6;
    in.target_quat[0] = 1.0;
    in.ee_pos[0] = 0.8 + d;
    in.ee_pos[2] = 1.6;
    in.ee_quat[0] = cos(theta / 2);
    in.ee_quat[3] = sin(theta / 2);
    return in;
}

static void defaults_and_both_thresholds(void **state)
{
    ffm_handover h;
    ffm_baseline_input in;
    (void)state;
    assert_int_equal(ffm_handover_init(&h), 0);
    assert_true(h.d_m == FFM_HANDOVER_D_M && h.theta_rad == FFM_HANDOVER_THETA_RAD);
    assert_true(fabs(FFM_HANDOVER_THETA_RAD - 10.0 * FFM_PI / 180.0) < 1e-15);
    in = at(0.5, 0.0);          /* far, aligned */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    assert_true(fabs(h.d - 0.5) < 1e-12 && fabs(h.theta) < 1e-12);
    in = at(0.05, 0.3);         /* near, turned 17 deg */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    assert_true(fabs(h.theta - 0.3) < 1e-12);
    in = at(0.1001, 0.1);       /* just outside in distance */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    assert_int_equal(h.handovers, 0);
    in = at(0.0999, 0.17);      /* both within */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    assert_int_equal(h.handovers, 1);
}

/* mlp-rate's thresholds: the paper's capture region, 0.2 m and 30 deg */
static void the_rate_thresholds_are_the_papers_region(void **state)
{
    ffm_handover h;
    ffm_baseline_input in;
    (void)state;
    assert_int_equal(ffm_handover_init_rate(&h), 0);
    assert_true(h.d_m == FFM_HANDOVER_RATE_D_M && h.theta_rad == FFM_HANDOVER_RATE_THETA_RAD);
    assert_true(fabs(FFM_HANDOVER_RATE_D_M - 0.2) < 1e-15 && fabs(FFM_HANDOVER_RATE_THETA_RAD - FFM_PI / 6.0) < 1e-15);
    in = at(0.2001, 0.1);       /* just outside in distance */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    in = at(0.15, 0.53);        /* within in distance, 30.4 deg */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    in = at(0.1999, 0.52);      /* both within */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    assert_int_equal(ffm_handover_init_rate(NULL), FFM_FAULT_NULL_ARG);
}

static void sticky_until_reset(void **state)
{
    ffm_handover h;
    ffm_baseline_input in = at(0.01, 0.01);
    (void)state;
    ffm_handover_init(&h);
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    in = at(1.0, 1.0);          /* out of the region again: still HOLD, the error not recomputed */
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    assert_true(fabs(h.d - 0.01) < 1e-12);
    ffm_handover_reset(&h);
    assert_int_equal(h.phase, FFM_HANDOVER_REACH);
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    in = at(0.01, 0.01);
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    assert_int_equal(h.handovers, 2);   /* counts over the struct's life, not per stream */
}

static void thresholds_are_set_and_checked(void **state)
{
    ffm_handover h;
    ffm_baseline_input in = at(0.15, 0.2);
    const double bad[][2] = {{0.0, 0.1}, {-0.1, 0.1}, {1.01, 0.1}, {NAN, 0.1}, {0.1, 0.0}, {0.1, 3.2}, {0.1, NAN},
                             {INFINITY, 0.1}};
    size_t i;
    (void)state;
    ffm_handover_init(&h);
    for (i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(ffm_handover_set(&h, bad[i][0], bad[i][1]), FFM_FAULT_INPUT_RANGE);
        assert_true(h.d_m == FFM_HANDOVER_D_M && h.theta_rad == FFM_HANDOVER_THETA_RAD);
    }
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    assert_int_equal(ffm_handover_set(&h, 0.2, 0.25), 0);
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_HOLD);
    assert_int_equal(ffm_handover_set(&h, 1.0, FFM_PI), 0);   /* the bounds are allowed */
}

static void nan_keeps_the_phase_and_null_is_refused(void **state)
{
    ffm_handover h;
    ffm_baseline_input in = at(0.0, 0.0);
    (void)state;
    ffm_handover_init(&h);
    in.ee_pos[1] = NAN;
    assert_int_equal(ffm_handover_update(&h, &in), FFM_HANDOVER_REACH);
    assert_int_equal(h.handovers, 0);
    assert_int_equal(ffm_handover_init(NULL), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_handover_set(NULL, 0.1, 0.1), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_handover_update(NULL, &in), -1);
    assert_int_equal(ffm_handover_update(&h, NULL), -1);
    ffm_handover_reset(NULL);   /* no crash */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(defaults_and_both_thresholds),
        cmocka_unit_test(the_rate_thresholds_are_the_papers_region),
        cmocka_unit_test(sticky_until_reset),
        cmocka_unit_test(thresholds_are_set_and_checked),
        cmocka_unit_test(nan_keeps_the_phase_and_null_is_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
