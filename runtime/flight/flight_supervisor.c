#include "flight_supervisor.h"

#include <string.h>

void flight_supervisor_init(flight_supervisor *s, int stale_limit_ticks)
{
    memset(s, 0, sizeof *s);
    s->mode = FLIGHT_MODE_SAFE;   /* no state yet: nothing to act on */
    s->stale_limit_ticks = stale_limit_ticks < 0 ? 0 : stale_limit_ticks;
    s->newest_seq = -1;
}

flight_state_class flight_supervisor_offer(flight_supervisor *s, int32_t episode, int64_t seq)
{
    s->c.states_received++;
    if (!s->have_stream || episode != s->episode || (seq == 0 && s->newest_seq != 0)) {
        if (s->have_stream) s->c.stream_restarts++;
        s->have_stream = 1;
        s->episode = episode;
        s->newest_seq = seq;
        s->c.states_accepted++;
        return FLIGHT_STATE_RESTART;
    }
    if (seq == s->newest_seq) {
        s->c.duplicate_states++;
        return FLIGHT_STATE_DUPLICATE;
    }
    if (seq < s->newest_seq) {
        s->c.rejected_states++;
        return FLIGHT_STATE_OUT_OF_ORDER;
    }
    if (seq > s->newest_seq + 1) s->c.sequence_gaps += seq - s->newest_seq - 1;
    s->newest_seq = seq;
    s->c.states_accepted++;
    return FLIGHT_STATE_ACCEPTED;
}

flight_transition flight_supervisor_tick(flight_supervisor *s, int fresh, uint32_t core_faults)
{
    flight_transition t;
    int want = s->mode;
    t.changed = 0;
    t.from_mode = s->mode;
    t.reason = 0;
    s->c.ticks++;
    if (fresh) {
        s->ticks_since_fresh = 0;
        if (core_faults != 0) {
            s->c.core_faults++;
            want = FLIGHT_MODE_SAFE;
            t.reason = FLIGHT_REASON_CORE_FAULT;
        } else {
            want = FLIGHT_MODE_NOMINAL;
            t.reason = FLIGHT_REASON_RECOVERED;
        }
    } else {
        s->ticks_since_fresh++;
        s->c.stale_ticks++;
        if (s->ticks_since_fresh > s->stale_limit_ticks) {
            want = FLIGHT_MODE_SAFE;
            t.reason = FLIGHT_REASON_STALE;
        }
    }
    if (want != s->mode) {
        t.changed = 1;
        s->mode = want;
        if (want == FLIGHT_MODE_SAFE) s->c.safe_mode_entries++;
    }
    t.to_mode = s->mode;
    if (!t.changed) t.reason = 0;
    if (s->mode == FLIGHT_MODE_SAFE) s->c.safe_mode_ticks++;
    return t;
}

void flight_histogram_add(flight_histogram *h, double us)
{
    int bin;
    if (!(us >= 0.0)) us = 0.0;
    if (us > h->max_us) h->max_us = us;
    bin = us >= (double)FLIGHT_HIST_BINS ? FLIGHT_HIST_BINS : (int)us;
    h->bins[bin]++;
    h->count++;
}

double flight_histogram_percentile_us(const flight_histogram *h, double p)
{
    int64_t need, seen = 0;
    int b;
    if (h->count == 0) return 0.0;
    if (p < 0.0) p = 0.0;
    if (p > 1.0) p = 1.0;
    need = (int64_t)(p * (double)h->count + 0.999999);
    if (need < 1) need = 1;
    for (b = 0; b <= FLIGHT_HIST_BINS; b++) {
        seen += h->bins[b];
        if (seen >= need) return b == FLIGHT_HIST_BINS ? h->max_us : (double)(b + 1);
    }
    return h->max_us;
}
