#include "flight_supervisor.h"

#include <string.h>

void flight_supervisor_init(flight_supervisor *s, int stale_limit_ticks)
{
    memset(s, 0, sizeof *s);
    s->mode = FLIGHT_MODE_SAFE;   /* no state yet: nothing to act on */
    s->stale_limit_ticks = stale_limit_ticks < 0 ? 0 : stale_limit_ticks;
    s->newest_seq = -1;
}

int flight_state_is_fresh(flight_state_class cls)
{
    return cls == FLIGHT_STATE_ACCEPTED || cls == FLIGHT_STATE_RESTART;
}

static flight_state_class adopt(flight_supervisor *s, int32_t episode, int64_t seq)
{
    if (s->have_stream) s->c.stream_restarts++;
    s->have_stream = 1;
    s->episode = episode;
    s->newest_seq = seq;
    s->c.states_accepted++;
    memset(s->cand, 0, sizeof s->cand);
    return FLIGHT_STATE_RESTART;
}

/* A rejected but plausible state: track its stream; 1 when that stream has earned a resync. */
static int track_candidate(flight_supervisor *s, int32_t episode, int64_t seq)
{
    flight_candidate *c = NULL;
    int i;
    for (i = 0; i < FLIGHT_RESYNC_SLOTS; i++) {
        flight_candidate *k = &s->cand[i];
        if (k->seen > 0 && k->episode == episode && seq >= k->seq && seq - k->seq <= FLIGHT_MAX_SEQ_JUMP) { c = k; break; }
    }
    if (c == NULL) {             /* a new one replaces the least seen (a flood of one-offs cannot evict a stream) */
        c = &s->cand[0];
        for (i = 1; i < FLIGHT_RESYNC_SLOTS; i++)
            if (s->cand[i].seen < c->seen || (s->cand[i].seen == c->seen && s->cand[i].last < c->last)) c = &s->cand[i];
        c->episode = episode;
        c->seen = 0;
    }
    c->seq = seq;
    c->seen++;
    c->last = s->c.states_received;
    return c->seen >= FLIGHT_RESYNC_STATES && s->ticks_since_fresh > s->stale_limit_ticks;
}

static flight_state_class reject(flight_supervisor *s, flight_state_class cls, int32_t episode, int64_t seq)
{
    if (cls != FLIGHT_STATE_INVALID && track_candidate(s, episode, seq)) {
        s->c.resyncs++;
        return adopt(s, episode, seq);
    }
    s->c.rejected_states++;
    s->rejected_since_fresh++;
    if (cls == FLIGHT_STATE_JUMP || (cls == FLIGHT_STATE_INVALID && seq > FLIGHT_SEQ_MAX)) s->c.sequence_jumps++;
    if (cls == FLIGHT_STATE_OTHER_EPISODE) s->c.other_episode_states++;
    return cls;
}

flight_state_class flight_supervisor_offer(flight_supervisor *s, int32_t episode, int64_t seq)
{
    s->c.states_received++;
    if (seq < 0 || seq > FLIGHT_SEQ_MAX || episode < 0) return reject(s, FLIGHT_STATE_INVALID, episode, seq);
    if (!s->have_stream) return adopt(s, episode, seq);
    if (episode != s->episode) {
        if ((seq == 0 && episode == 0) || ((int64_t)episode == (int64_t)s->episode + 1 && seq <= FLIGHT_MAX_SEQ_JUMP))
            return adopt(s, episode, seq);
        return reject(s, FLIGHT_STATE_OTHER_EPISODE, episode, seq);
    }
    if (seq == s->newest_seq) {
        s->c.duplicate_states++;
        return FLIGHT_STATE_DUPLICATE;
    }
    if (seq == 0) return adopt(s, episode, seq);   /* a restarted simulator */
    if (seq < s->newest_seq) return reject(s, FLIGHT_STATE_OUT_OF_ORDER, episode, seq);
    if (seq - s->newest_seq > FLIGHT_MAX_SEQ_JUMP) return reject(s, FLIGHT_STATE_JUMP, episode, seq);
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
        s->rejected_since_fresh = 0;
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
            t.reason = FLIGHT_REASON_STALE | (s->rejected_since_fresh > 0 ? FLIGHT_REASON_INVALID : 0);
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
