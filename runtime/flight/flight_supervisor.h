/* The flight runtime's mode logic, with no I/O: which states to accept, when to enter and leave safe mode,
 * and the counters flight software keeps (cf. F Prime rate groups, cFS scheduler). The LCM adapter feeds it;
 * cmocka tests drive it directly. C99, no heap, no globals. */
#ifndef FLIGHT_SUPERVISOR_H
#define FLIGHT_SUPERVISOR_H

#include <stdint.h>

enum { FLIGHT_MODE_NOMINAL = 0, FLIGHT_MODE_SAFE = 1 };   /* = joint_command_t.MODE_* */

/* reasons, = runtime_event_t.REASON_* */
#define FLIGHT_REASON_STALE      1
#define FLIGHT_REASON_INVALID    2
#define FLIGHT_REASON_CORE_FAULT 4
#define FLIGHT_REASON_RECOVERED  8
#define FLIGHT_REASON_START      16

typedef enum {
    FLIGHT_STATE_ACCEPTED = 0,   /* fresh: the next seq (or a gap forward) of the current stream */
    FLIGHT_STATE_RESTART,        /* a new episode or a restarted simulator (seq 0): accepted, stream reset */
    FLIGHT_STATE_DUPLICATE,      /* the seq already answered: answer it again (lockstep retransmission) */
    FLIGHT_STATE_OUT_OF_ORDER    /* older than the newest accepted: rejected */
} flight_state_class;

/* Histogram of durations: 1 us bins up to FLIGHT_HIST_BINS us, one overflow bin. */
#define FLIGHT_HIST_BINS 5000

typedef struct {
    double max_us;
    int64_t count;
    uint32_t bins[FLIGHT_HIST_BINS + 1];
} flight_histogram;

typedef struct {
    int64_t ticks;              /* rate-group ticks (real time) or states handled (lockstep) */
    int64_t cycle_slips;        /* ticks whose work ended after the next release */
    int64_t states_received;
    int64_t states_accepted;
    int64_t rejected_states;    /* out of order or invalid */
    int64_t duplicate_states;
    int64_t stream_restarts;
    int64_t stale_ticks;        /* ticks with no fresh state */
    int64_t safe_mode_ticks;
    int64_t safe_mode_entries;
    int64_t core_faults;        /* ticks whose state the core refused */
    int64_t sequence_gaps;      /* states skipped forward (lost or not yet seen) */
    flight_histogram compute;   /* core time per tick (observation, guards, forward pass) */
    flight_histogram jitter;    /* |tick period - nominal period|, real time only */
} flight_counters;

typedef struct {
    int mode;
    int stale_limit_ticks;      /* more than this many ticks without a fresh state -> safe */
    int have_stream;
    int32_t episode;
    int64_t newest_seq;         /* newest accepted seq of the current stream */
    int64_t ticks_since_fresh;
    flight_counters c;
} flight_supervisor;

typedef struct {                /* what a tick did to the mode */
    int changed;
    int from_mode, to_mode;
    int32_t reason;
} flight_transition;

void flight_supervisor_init(flight_supervisor *s, int stale_limit_ticks);

/* Classify an incoming state by (episode, seq); updates the stream and the counters. */
flight_state_class flight_supervisor_offer(flight_supervisor *s, int32_t episode, int64_t seq);

/* End of a tick. fresh: a state accepted this tick was acted on; core_faults: the core's fault bits for it
 * (0 when it gave a valid action). Returns the transition, if any; afterwards s->mode is the mode the
 * command of this tick was computed in (safe -> the command is zero torque). */
flight_transition flight_supervisor_tick(flight_supervisor *s, int fresh, uint32_t core_faults);

void flight_histogram_add(flight_histogram *h, double us);
double flight_histogram_percentile_us(const flight_histogram *h, double p);   /* p in [0, 1]; a bin's upper edge */

#endif
