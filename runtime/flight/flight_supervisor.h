/* The flight runtime's mode logic, with no I/O: which states to accept, when to enter and leave safe mode,
 * and the counters flight software keeps (cf. F Prime rate groups, cFS scheduler). The LCM adapter feeds it;
 * cmocka tests drive it directly. C99, no heap, no globals. */
#ifndef FLIGHT_SUPERVISOR_H
#define FLIGHT_SUPERVISOR_H

#include <stdint.h>

#include "ffm_runtime_health_t_fields.h"   /* generated: lcmtypes/gen_fields.py */

enum { FLIGHT_MODE_NOMINAL = 0, FLIGHT_MODE_SAFE = 1 };   /* = joint_command_t.MODE_* */

/* reasons, = runtime_event_t.REASON_* (bits; checked at compile time in flight_constants.c).
 * STALE: nothing fresh for more than the stale limit; with INVALID too when states did arrive in that time
 * but were rejected (a forgery, a replay, a stream not adopted yet). START: the event main publishes. */
#define FLIGHT_REASON_STALE      1
#define FLIGHT_REASON_INVALID    2
#define FLIGHT_REASON_CORE_FAULT 4
#define FLIGHT_REASON_RECOVERED  8
#define FLIGHT_REASON_START      16

/* The bus is not an authority: any process on the host can publish a state, so a state is adopted only by
 * the rules below (the node's contract, sim_ode/ffsim_node.cpp: episodes counted from 0, seq 0..steps each
 * episode, steps <= 1e6), and a rejected state is counted, never answered, never adopted.
 *
 * FLIGHT_SEQ_MAX: the node's --steps maximum; a seq above it (or a negative one, or a negative episode)
 * cannot come from the node and is rejected whatever the stream.
 * FLIGHT_MAX_SEQ_JUMP: the largest forward jump within a stream that is taken as lost states (a gap). 1200
 * steps = 30 s at 40 Hz: three default episodes (400 steps), far more than any loss or freeze the tests
 * make (1 s). A larger jump is rejected and counted as a sequence jump. The bound only chooses the path, it
 * cannot lock anyone out: a forged jump below it that is adopted turns the real states into rejected
 * ones, and a real stream that is rejected for whatever reason takes over by the resync rule below.
 * FLIGHT_RESYNC_STATES: resync. When the adopted stream has been stale for more than the stale limit (the
 * runtime is in safe mode, or about to be), a rejected stream that has kept coming, FLIGHT_RESYNC_STATES
 * states of one episode with non-decreasing seq (a lockstep node re-sends one seq while it waits), is
 * adopted as a restart. A forgery can thus never hold the runtime in safe mode for longer than the stale
 * limit plus a few states of the real stream; and it cannot take over a stream that stays fresh. */
#define FLIGHT_SEQ_MAX        1000000
#define FLIGHT_MAX_SEQ_JUMP   1200
#define FLIGHT_RESYNC_STATES  3
#define FLIGHT_RESYNC_SLOTS   8   /* rejected streams tracked at once; the least seen (then the least recently
                                   * seen) is replaced: one-off forgeries between two real states evict only
                                   * each other, though a flood of many can delay a resync until it stops */

typedef enum {
    FLIGHT_STATE_ACCEPTED = 0,   /* fresh: the next seq (or a gap forward of at most FLIGHT_MAX_SEQ_JUMP) */
    FLIGHT_STATE_RESTART,        /* by the rules: accepted, stream reset. The first state; seq 0 of the current
                                  * episode (a restarted simulator); seq 0 of episode 0 (a restarted node counts
                                  * from 0 again); the next episode (current + 1) at seq <= FLIGHT_MAX_SEQ_JUMP;
                                  * or a resync (see above) */
    FLIGHT_STATE_DUPLICATE,      /* the seq already answered: answer it again (lockstep retransmission) */
    FLIGHT_STATE_OUT_OF_ORDER,   /* older than the newest accepted: rejected */
    FLIGHT_STATE_JUMP,           /* more than FLIGHT_MAX_SEQ_JUMP ahead of the newest: rejected */
    FLIGHT_STATE_OTHER_EPISODE,  /* another episode, not a restart by the rules (a replay, a forgery): rejected */
    FLIGHT_STATE_INVALID         /* negative seq or episode, or seq > FLIGHT_SEQ_MAX: rejected */
} flight_state_class;

/* 1 when the class is adopted (acted on), 0 when it must be neither acted on nor answered. */
int flight_state_is_fresh(flight_state_class cls);

/* Histogram of durations: 1 us bins up to FLIGHT_HIST_BINS us, one overflow bin. */
#define FLIGHT_HIST_BINS 5000

typedef struct {
    double max_us;
    int64_t count;
    uint32_t bins[FLIGHT_HIST_BINS + 1];
} flight_histogram;

/* The counters: those runtime_health_t carries are its int64 counter fields, derived from
 * lcmtypes/runtime_health_t.lcm (FFM_RUNTIME_HEALTH_T_COUNTERS, lcmtypes/gen_fields.py): ticks, cycle_slips,
 * states_received, stale_ticks, rejected_states (every rejected state: out of order, jump, other episode,
 * invalid, undecodable), duplicate_states, sequence_gaps (states skipped forward: lost or not yet seen),
 * stream_restarts, safe_mode_ticks, safe_mode_entries, core_faults (ticks whose state the core refused).
 * A tick is a rate-group tick (real time) or a handled state (lockstep). The rest are the runtime's own,
 * FLIGHT_LOCAL_COUNTERS (in the summary, not on the wire). The supervisor's sequence_jumps, other_episode_states
 * and resyncs are on the wire too. */
#define FLIGHT_LOCAL_COUNTERS(X) \
    X(int64_t, states_accepted, 1)

typedef struct {
#define FLIGHT_X(type, name, n) type name;
    FFM_RUNTIME_HEALTH_T_COUNTERS(FLIGHT_X)
    FLIGHT_LOCAL_COUNTERS(FLIGHT_X)
#undef FLIGHT_X
    flight_histogram compute;   /* core time per tick (observation, guards, forward pass) */
    flight_histogram jitter;    /* |tick period - nominal period|, real time only */
    flight_histogram latency;   /* state received -> its command published (flight_loop.c measures, not the supervisor) */
} flight_counters;

typedef struct {              /* a rejected stream, tracked for the resync rule */
    int32_t episode;
    int64_t seq;                /* newest seq seen of it */
    int64_t seen;               /* states of it seen (0: slot unused) */
    int64_t last;               /* states_received when it was last seen */
} flight_candidate;

typedef struct {
    int mode;
    int stale_limit_ticks;      /* more than this many ticks without a fresh state -> safe */
    int have_stream;
    int32_t episode;
    int64_t newest_seq;         /* newest accepted seq of the current stream */
    int64_t ticks_since_fresh;
    int64_t rejected_since_fresh;   /* states rejected since the last fresh one: a stale entry is also INVALID */
    flight_candidate cand[FLIGHT_RESYNC_SLOTS];
    flight_counters c;
} flight_supervisor;

typedef struct {                /* what a tick did to the mode */
    int changed;
    int from_mode, to_mode;
    int32_t reason;
} flight_transition;

void flight_supervisor_init(flight_supervisor *s, int stale_limit_ticks);

/* Classify an incoming state by (episode, seq); updates the stream and the counters. Only the classes of
 * FLIGHT_STATE_IS_FRESH are adopted; every rejected one is counted in rejected_states. */
flight_state_class flight_supervisor_offer(flight_supervisor *s, int32_t episode, int64_t seq);

/* End of a tick. fresh: a state accepted this tick was acted on; core_faults: the core's fault bits for it
 * (0 when it gave a valid action). Returns the transition, if any; afterwards s->mode is the mode the
 * command of this tick was computed in (safe -> the command is zero torque). */
flight_transition flight_supervisor_tick(flight_supervisor *s, int fresh, uint32_t core_faults);

void flight_histogram_add(flight_histogram *h, double us);
double flight_histogram_percentile_us(const flight_histogram *h, double p);   /* p in [0, 1]; a bin's upper edge */

#endif
