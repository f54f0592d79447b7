/* cmocka tests of the flight supervisor: which states it accepts, when it enters and leaves safe mode,
 * and what it counts. No I/O: the LCM adapter is tested end to end in tests/e2e. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "flight_supervisor.h"

static flight_supervisor sup(int stale_limit)
{
    flight_supervisor s;
    flight_supervisor_init(&s, stale_limit);
    return s;
}

static void starts_safe_and_goes_nominal_on_the_first_valid_state(void **unused)
{
    flight_supervisor s = sup(2);
    flight_transition t;
    (void)unused;
    assert_int_equal(s.mode, FLIGHT_MODE_SAFE);
    assert_int_equal(flight_supervisor_offer(&s, 0, 0), FLIGHT_STATE_RESTART);
    t = flight_supervisor_tick(&s, 1, 0);
    assert_true(t.changed);
    assert_int_equal(t.to_mode, FLIGHT_MODE_NOMINAL);
    assert_int_equal(t.reason, FLIGHT_REASON_RECOVERED);
    assert_int_equal(s.c.safe_mode_entries, 0);
}

static void stale_for_more_than_the_limit_enters_safe_on_the_next_tick(void **unused)
{
    flight_supervisor s = sup(2);
    flight_transition t;
    (void)unused;
    flight_supervisor_offer(&s, 0, 0);
    flight_supervisor_tick(&s, 1, 0);
    t = flight_supervisor_tick(&s, 0, 0);      /* 1 tick without a state: tolerated */
    assert_false(t.changed);
    t = flight_supervisor_tick(&s, 0, 0);      /* 2: still tolerated */
    assert_false(t.changed);
    assert_int_equal(s.mode, FLIGHT_MODE_NOMINAL);
    t = flight_supervisor_tick(&s, 0, 0);      /* 3 > 2: safe */
    assert_true(t.changed);
    assert_int_equal(t.to_mode, FLIGHT_MODE_SAFE);
    assert_int_equal(t.reason, FLIGHT_REASON_STALE);
    assert_int_equal(s.c.stale_ticks, 3);
    assert_int_equal(s.c.safe_mode_entries, 1);
    assert_int_equal(s.c.safe_mode_ticks, 1);
    assert_int_equal(flight_supervisor_offer(&s, 0, 1), FLIGHT_STATE_ACCEPTED);
    t = flight_supervisor_tick(&s, 1, 0);      /* valid fresh data brings it back */
    assert_true(t.changed);
    assert_int_equal(t.to_mode, FLIGHT_MODE_NOMINAL);
}

static void a_core_fault_is_safe_for_that_tick_only(void **unused)
{
    flight_supervisor s = sup(2);
    flight_transition t;
    (void)unused;
    flight_supervisor_offer(&s, 0, 0);
    flight_supervisor_tick(&s, 1, 0);
    flight_supervisor_offer(&s, 0, 1);
    t = flight_supervisor_tick(&s, 1, 0x0002);
    assert_int_equal(t.to_mode, FLIGHT_MODE_SAFE);
    assert_int_equal(t.reason, FLIGHT_REASON_CORE_FAULT);
    assert_int_equal(s.c.core_faults, 1);
    flight_supervisor_offer(&s, 0, 2);
    t = flight_supervisor_tick(&s, 1, 0);
    assert_int_equal(t.to_mode, FLIGHT_MODE_NOMINAL);
    t = flight_supervisor_tick(&s, 1, 0);      /* already nominal: no event */
    assert_false(t.changed);
}

static void out_of_order_and_duplicates_are_classified_and_counted(void **unused)
{
    flight_supervisor s = sup(2);
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 3, 0), FLIGHT_STATE_RESTART);
    assert_int_equal(flight_supervisor_offer(&s, 3, 1), FLIGHT_STATE_ACCEPTED);
    assert_int_equal(flight_supervisor_offer(&s, 3, 5), FLIGHT_STATE_ACCEPTED);
    assert_int_equal(s.c.sequence_gaps, 3);
    assert_int_equal(flight_supervisor_offer(&s, 3, 5), FLIGHT_STATE_DUPLICATE);
    assert_int_equal(flight_supervisor_offer(&s, 3, 4), FLIGHT_STATE_OUT_OF_ORDER);
    assert_int_equal(s.c.rejected_states, 1);
    assert_int_equal(s.c.duplicate_states, 1);
    /* a restarted simulator starts again at seq 0; a new episode at any seq */
    assert_int_equal(flight_supervisor_offer(&s, 3, 0), FLIGHT_STATE_RESTART);
    assert_int_equal(flight_supervisor_offer(&s, 4, 7), FLIGHT_STATE_RESTART);
    assert_int_equal(s.c.stream_restarts, 2);
    assert_int_equal(s.c.states_received, 7);
    assert_int_equal(s.c.states_accepted, 5);
}

static void stale_limit_zero_means_every_missing_state_is_safe(void **unused)
{
    flight_supervisor s = sup(0);
    flight_transition t;
    (void)unused;
    flight_supervisor_offer(&s, 0, 0);
    flight_supervisor_tick(&s, 1, 0);
    t = flight_supervisor_tick(&s, 0, 0);
    assert_int_equal(t.to_mode, FLIGHT_MODE_SAFE);
}

static void compute_time_percentiles(void **unused)
{
    flight_supervisor s = sup(2);
    int i;
    (void)unused;
    flight_histogram *h = &s.c.compute;
    assert_true(flight_histogram_percentile_us(h, 0.99) == 0.0);
    for (i = 0; i < 98; i++) flight_histogram_add(h, 10.2);
    flight_histogram_add(h, 50.0);
    flight_histogram_add(h, 9000.0);   /* beyond the histogram: the overflow bin */
    assert_true(flight_histogram_percentile_us(h, 0.5) == 11.0);
    assert_true(flight_histogram_percentile_us(h, 0.99) == 51.0);
    assert_true(flight_histogram_percentile_us(h, 1.0) == 9000.0);
    assert_true(h->max_us == 9000.0);
    flight_histogram_add(h, -1.0);      /* a clock step backwards counts as 0, not as garbage */
    assert_int_equal(h->bins[0], 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(starts_safe_and_goes_nominal_on_the_first_valid_state),
        cmocka_unit_test(stale_for_more_than_the_limit_enters_safe_on_the_next_tick),
        cmocka_unit_test(a_core_fault_is_safe_for_that_tick_only),
        cmocka_unit_test(out_of_order_and_duplicates_are_classified_and_counted),
        cmocka_unit_test(stale_limit_zero_means_every_missing_state_is_safe),
        cmocka_unit_test(compute_time_percentiles),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
