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

/* A supervisor (sup) that has taken episode 0's first state (seq 0) and gone NOMINAL on it. */
static flight_supervisor nominal_sup(int stale_limit)
{
    flight_supervisor s = sup(stale_limit);
    flight_supervisor_offer(&s, 0, 0);
    flight_supervisor_tick(&s, 1, 0);
    return s;
}

/* n ticks in a row with no fresh state; the last one's transition. */
static flight_transition ticks_without_a_state(flight_supervisor *s, int n)
{
    flight_transition t = flight_supervisor_tick(s, 0, 0);
    int i;
    for (i = 1; i < n; i++) t = flight_supervisor_tick(s, 0, 0);
    return t;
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
    flight_supervisor s = nominal_sup(2);
    flight_transition t;
    (void)unused;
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
    flight_supervisor s = nominal_sup(2);
    flight_transition t;
    (void)unused;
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
    flight_supervisor s = nominal_sup(0);
    (void)unused;
    assert_int_equal(ticks_without_a_state(&s, 1).to_mode, FLIGHT_MODE_SAFE);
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

/* issue 16: the state -> command histogram and p99.9: one slow answer in 1000 is the p99.9, two are beyond it */
static void latency_p999_reads_the_tail(void **unused)
{
    flight_supervisor s = sup(2);
    flight_histogram *h = &s.c.latency;
    int i;
    (void)unused;
    for (i = 0; i < 998; i++) flight_histogram_add(h, 120.4);
    flight_histogram_add(h, 480.0);
    flight_histogram_add(h, 2500.0);
    assert_true(flight_histogram_percentile_us(h, 0.5) == 121.0);
    assert_true(flight_histogram_percentile_us(h, 0.99) == 121.0);
    assert_true(flight_histogram_percentile_us(h, 0.999) == 481.0);
    assert_true(flight_histogram_percentile_us(h, 1.0) == 2501.0);
    assert_true(h->max_us == 2500.0);
    assert_int_equal(s.c.deadline_misses, 0);   /* a health counter of the .lcm file, in flight_counters */
    assert_int_equal(s.c.watchdog_ticks, 0);
}

/* ---- the bus is not an authority (issue 13): forged, replayed and absurd states ---------------------- */

/* A stream of episode `ep` from seq `from` to `to`, each state acted on in its own tick; 1 when all fresh. */
static int fly(flight_supervisor *s, int32_t ep, int64_t from, int64_t to)
{
    int64_t q;
    for (q = from; q <= to; q++) {
        flight_state_class c = flight_supervisor_offer(s, ep, q);
        flight_supervisor_tick(s, flight_state_is_fresh(c), 0);
        if (!flight_state_is_fresh(c)) return 0;
    }
    return 1;
}

/* A supervisor (sup) that has flown episode ep from seq 0 to last, every state fresh. */
static flight_supervisor flown(int stale_limit, int32_t ep, int64_t last)
{
    flight_supervisor s = sup(stale_limit);
    assert_true(fly(&s, ep, 0, last));
    return s;
}

static void a_forged_seq_of_ten_to_the_twelve_is_rejected_counted_and_never_adopted(void **unused)
{
    flight_supervisor s = flown(2, 0, 10);
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 0, 1000000000000LL), FLIGHT_STATE_INVALID);
    assert_int_equal(s.newest_seq, 10);                        /* not adopted */
    assert_int_equal(s.c.sequence_jumps, 1);
    assert_int_equal(s.c.rejected_states, 1);
    assert_int_equal(s.c.sequence_gaps, 0);
    assert_int_equal(flight_supervisor_offer(&s, 0, 11), FLIGHT_STATE_ACCEPTED);   /* the real stream goes on */
    flight_supervisor_tick(&s, 1, 0);
    assert_int_equal(s.mode, FLIGHT_MODE_NOMINAL);
    assert_int_equal(s.newest_seq, 11);
}

static void a_forged_seq_of_ten_to_the_twelve_is_not_adopted_as_the_first_state_either(void **unused)
{
    flight_supervisor s = sup(2);
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 0, 1000000000000LL), FLIGHT_STATE_INVALID);
    assert_false(s.have_stream);
    assert_int_equal(flight_supervisor_offer(&s, 0, 3), FLIGHT_STATE_RESTART);
    assert_int_equal(s.c.stream_restarts, 0);
}

static void a_forward_jump_beyond_the_bound_is_rejected_and_counted(void **unused)
{
    flight_supervisor s = flown(2, 2, 5);
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 2, 5 + FLIGHT_MAX_SEQ_JUMP + 1), FLIGHT_STATE_JUMP);
    assert_int_equal(flight_supervisor_offer(&s, 2, FLIGHT_SEQ_MAX + 1), FLIGHT_STATE_INVALID);
    assert_int_equal(s.c.sequence_jumps, 2);
    assert_int_equal(s.c.rejected_states, 2);
    assert_int_equal(s.newest_seq, 5);
    /* the largest jump the bound allows is a gap, as before */
    assert_int_equal(flight_supervisor_offer(&s, 2, 5 + FLIGHT_MAX_SEQ_JUMP), FLIGHT_STATE_ACCEPTED);
    assert_int_equal(s.c.sequence_gaps, FLIGHT_MAX_SEQ_JUMP - 1);
}

static void a_negative_seq_or_episode_is_rejected(void **unused)
{
    flight_supervisor s = sup(2);
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 0, -1), FLIGHT_STATE_INVALID);      /* not even as a first state */
    assert_int_equal(flight_supervisor_offer(&s, -1, 0), FLIGHT_STATE_INVALID);
    assert_false(s.have_stream);
    assert_true(fly(&s, 0, 0, 3));
    assert_int_equal(flight_supervisor_offer(&s, 0, -5), FLIGHT_STATE_INVALID);
    assert_int_equal(flight_supervisor_offer(&s, -2, 4), FLIGHT_STATE_INVALID);
    assert_int_equal(flight_supervisor_offer(&s, INT32_MIN, 0), FLIGHT_STATE_INVALID);
    assert_int_equal(flight_supervisor_offer(&s, 0, INT64_MIN), FLIGHT_STATE_INVALID);
    assert_int_equal(s.c.rejected_states, 6);
    assert_int_equal(s.episode, 0);
    assert_int_equal(s.newest_seq, 3);
}

static void another_episode_is_a_restart_only_by_the_rules(void **unused)
{
    flight_supervisor s = flown(2, 3, 50);
    (void)unused;
    /* a replay of an older episode, a far future episode, an episode skipped, the next one far in: rejected */
    assert_int_equal(flight_supervisor_offer(&s, 1, 30), FLIGHT_STATE_OTHER_EPISODE);
    assert_int_equal(flight_supervisor_offer(&s, 2, 0), FLIGHT_STATE_OTHER_EPISODE);
    assert_int_equal(flight_supervisor_offer(&s, 2147483647, 0), FLIGHT_STATE_OTHER_EPISODE);
    assert_int_equal(flight_supervisor_offer(&s, 5, 0), FLIGHT_STATE_OTHER_EPISODE);
    assert_int_equal(flight_supervisor_offer(&s, 4, FLIGHT_MAX_SEQ_JUMP + 1), FLIGHT_STATE_OTHER_EPISODE);
    assert_int_equal(s.c.other_episode_states, 5);
    assert_int_equal(s.c.rejected_states, 5);
    assert_int_equal(s.c.stream_restarts, 0);
    assert_int_equal(s.episode, 3);
    assert_int_equal(flight_supervisor_offer(&s, 3, 51), FLIGHT_STATE_ACCEPTED);
    /* the next episode (its first states may be lost in real time), and a restarted node (episode 0, seq 0) */
    assert_int_equal(flight_supervisor_offer(&s, 4, 0), FLIGHT_STATE_RESTART);
    assert_int_equal(flight_supervisor_offer(&s, 5, 2), FLIGHT_STATE_RESTART);
    assert_int_equal(flight_supervisor_offer(&s, 0, 0), FLIGHT_STATE_RESTART);
    assert_int_equal(s.c.stream_restarts, 3);
}

static void a_forgery_interleaved_with_the_real_stream_never_leaves_nominal(void **unused)
{
    flight_supervisor s = flown(2, 0, 10);
    int64_t q;
    (void)unused;
    for (q = 11; q < 200; q++) {
        /* a coherent forged stream of a replayed episode, an absurd seq and a far jump, each tick */
        assert_false(flight_state_is_fresh(flight_supervisor_offer(&s, 7, q)));
        assert_false(flight_state_is_fresh(flight_supervisor_offer(&s, 0, 1000000000000LL + q)));
        assert_false(flight_state_is_fresh(flight_supervisor_offer(&s, 0, q + 5000)));
        assert_int_equal(flight_supervisor_offer(&s, 0, q), FLIGHT_STATE_ACCEPTED);
        assert_false(flight_supervisor_tick(&s, 1, 0).changed);
        assert_int_equal(s.mode, FLIGHT_MODE_NOMINAL);
    }
    assert_int_equal(s.c.rejected_states, 3 * 189);
    assert_int_equal(s.c.safe_mode_entries, 0);
    assert_int_equal(s.c.resyncs, 0);
}

/* A forged restart that the rules cannot tell from a restarted node (episode 0, seq 0) is adopted; the real
 * stream, now rejected, takes over again once the forged stream is stale: safe for a few ticks, then NOMINAL. */
static void an_adopted_forgery_is_undone_when_the_real_stream_continues(void **unused)
{
    flight_supervisor s = flown(2, 3, 50);
    flight_transition t;
    int64_t q;
    int recovered_at = -1;
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 0, 0), FLIGHT_STATE_RESTART);   /* forged */
    flight_supervisor_tick(&s, 1, 0);
    for (q = 51; q < 60; q++) {
        flight_state_class c = flight_supervisor_offer(&s, 3, q);
        t = flight_supervisor_tick(&s, flight_state_is_fresh(c), 0);
        if (q < 54) assert_int_equal(c, FLIGHT_STATE_OTHER_EPISODE);
        if (q == 53) {                    /* 3 ticks without fresh > 2: safe, and it says states were rejected */
            assert_true(t.changed);
            assert_int_equal(t.to_mode, FLIGHT_MODE_SAFE);
            assert_int_equal(t.reason, FLIGHT_REASON_STALE | FLIGHT_REASON_INVALID);
        }
        if (c == FLIGHT_STATE_RESTART && recovered_at < 0) {
            recovered_at = (int)q;
            assert_true(t.changed);
            assert_int_equal(t.to_mode, FLIGHT_MODE_NOMINAL);
        }
        if (q > 54) assert_int_equal(c, FLIGHT_STATE_ACCEPTED);
    }
    assert_int_equal(recovered_at, 54);
    assert_int_equal(s.episode, 3);
    assert_int_equal(s.newest_seq, 59);
    assert_int_equal(s.c.resyncs, 1);
    assert_int_equal(s.mode, FLIGHT_MODE_NOMINAL);
}

/* The same with a forged jump inside the bound, and in lockstep, where the node re-sends one seq while it
 * waits for its answer: the re-sent state counts towards the resync, and one-off forgeries between the
 * re-sends (fewer than the slots) cannot evict it. */
static void a_lockstep_node_locked_out_by_an_adopted_jump_takes_over_again(void **unused)
{
    flight_supervisor s = flown(2, 0, 20);
    int i, adopted = 0;
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 0, 900), FLIGHT_STATE_ACCEPTED);   /* forged, within the bound */
    flight_supervisor_tick(&s, 1, 0);
    for (i = 0; i < 12 && !adopted; i++) {
        flight_state_class c;
        int k;
        for (k = 0; k < FLIGHT_RESYNC_SLOTS - 1; k++) flight_supervisor_offer(&s, 100 + i * 8 + k, 5 + k);   /* one-offs */
        c = flight_supervisor_offer(&s, 0, 21);                                        /* the node re-sends 21 */
        adopted = c == FLIGHT_STATE_RESTART;
        if (!adopted) { flight_supervisor_tick(&s, 0, 0); flight_supervisor_tick(&s, 0, 0); }   /* idle polls */
    }
    assert_true(adopted);
    assert_int_equal(s.newest_seq, 21);
    assert_int_equal(flight_supervisor_tick(&s, 1, 0).to_mode, FLIGHT_MODE_NOMINAL);
    assert_int_equal(flight_supervisor_offer(&s, 0, 22), FLIGHT_STATE_ACCEPTED);
}

/* A flood of one-offs can delay a resync, but once it stops the real stream takes over within a few states. */
static void after_a_flood_the_real_stream_takes_over(void **unused)
{
    flight_supervisor s = flown(2, 0, 20);
    int i, k;
    (void)unused;
    assert_int_equal(flight_supervisor_offer(&s, 1, 0), FLIGHT_STATE_RESTART);   /* a forged next episode */
    flight_supervisor_tick(&s, 1, 0);
    for (i = 0; i < 20; i++) {
        for (k = 0; k < 50; k++) assert_false(flight_state_is_fresh(flight_supervisor_offer(&s, 200 + k, i)));
        assert_false(flight_state_is_fresh(flight_supervisor_offer(&s, 0, 21 + i)));
        flight_supervisor_tick(&s, 0, 0);
    }
    assert_int_equal(s.mode, FLIGHT_MODE_SAFE);
    for (i = 20; i < 30 && !flight_state_is_fresh(flight_supervisor_offer(&s, 0, 21 + i)); i++) flight_supervisor_tick(&s, 0, 0);
    assert_true(i < 20 + FLIGHT_RESYNC_STATES);
    assert_int_equal(flight_supervisor_tick(&s, 1, 0).to_mode, FLIGHT_MODE_NOMINAL);
    assert_int_equal(s.episode, 0);
}

/* A stream that stays fresh is never taken over by a resync, however long the forgery goes on. */
static void a_coherent_forged_stream_cannot_take_over_a_fresh_one(void **unused)
{
    flight_supervisor s = flown(0, 1, 5);
    int64_t q;
    (void)unused;
    for (q = 6; q < 400; q++) {
        flight_supervisor_offer(&s, 1, q + 2000);     /* its own coherent stream, beyond the jump bound */
        flight_supervisor_offer(&s, 1, q - 3);        /* a replay of our own recent states */
        assert_int_equal(flight_supervisor_offer(&s, 1, q), FLIGHT_STATE_ACCEPTED);
        flight_supervisor_tick(&s, 1, 0);
    }
    assert_int_equal(s.c.resyncs, 0);
    assert_int_equal(s.c.safe_mode_entries, 0);
}

static void a_silent_stale_entry_says_stale_only(void **unused)
{
    flight_supervisor s = flown(1, 0, 3);
    flight_transition t;
    (void)unused;
    t = ticks_without_a_state(&s, 2);
    assert_int_equal(t.to_mode, FLIGHT_MODE_SAFE);
    assert_int_equal(t.reason, FLIGHT_REASON_STALE);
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
        cmocka_unit_test(a_forged_seq_of_ten_to_the_twelve_is_rejected_counted_and_never_adopted),
        cmocka_unit_test(a_forged_seq_of_ten_to_the_twelve_is_not_adopted_as_the_first_state_either),
        cmocka_unit_test(a_forward_jump_beyond_the_bound_is_rejected_and_counted),
        cmocka_unit_test(a_negative_seq_or_episode_is_rejected),
        cmocka_unit_test(another_episode_is_a_restart_only_by_the_rules),
        cmocka_unit_test(a_forgery_interleaved_with_the_real_stream_never_leaves_nominal),
        cmocka_unit_test(an_adopted_forgery_is_undone_when_the_real_stream_continues),
        cmocka_unit_test(a_lockstep_node_locked_out_by_an_adopted_jump_takes_over_again),
        cmocka_unit_test(after_a_flood_the_real_stream_takes_over),
        cmocka_unit_test(a_coherent_forged_stream_cannot_take_over_a_fresh_one),
        cmocka_unit_test(a_silent_stale_entry_says_stale_only),
        cmocka_unit_test(latency_p999_reads_the_tail),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
