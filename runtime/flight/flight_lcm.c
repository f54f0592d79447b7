/* ffm-flight's LCM adapter: subscribe, decode and classify states (the supervisor decides which are
 * adopted; a rejected state is neither acted on nor answered), encode and publish commands, mode events
 * and health. Every publish is checked and counted. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>

#include "ffm_episode_event_t.h"
#include "ffm_runtime_event_t.h"
#include "ffm_runtime_health_t.h"
#include "flight.h"
#include "flight_input.h"

/* The mirrored constants, checked against their one definition (the .lcm files, via lcm-gen). */
FLIGHT_STATIC_ASSERT(FLIGHT_MODE_NOMINAL == FFM_JOINT_COMMAND_T_MODE_NOMINAL, mode_nominal);
FLIGHT_STATIC_ASSERT(FLIGHT_MODE_SAFE == FFM_JOINT_COMMAND_T_MODE_SAFE, mode_safe);
FLIGHT_STATIC_ASSERT(FLIGHT_REASON_STALE == FFM_RUNTIME_EVENT_T_REASON_STALE, reason_stale);
FLIGHT_STATIC_ASSERT(FLIGHT_REASON_INVALID == FFM_RUNTIME_EVENT_T_REASON_INVALID, reason_invalid);
FLIGHT_STATIC_ASSERT(FLIGHT_REASON_CORE_FAULT == FFM_RUNTIME_EVENT_T_REASON_CORE_FAULT, reason_core_fault);
FLIGHT_STATIC_ASSERT(FLIGHT_REASON_RECOVERED == FFM_RUNTIME_EVENT_T_REASON_RECOVERED, reason_recovered);
FLIGHT_STATIC_ASSERT(FLIGHT_REASON_START == FFM_RUNTIME_EVENT_T_REASON_START, reason_start);
FLIGHT_STATIC_ASSERT(FLIGHT_TORQUE_DIM == sizeof(((ffm_joint_command_t *)0)->torque) / sizeof(double), torque_dim);

void flight_lcm_on_state_bytes(flight *f, const void *bytes, size_t len)
{
    ffm_robot_state_t msg;
    flight_state_class cls;
    /* decoded here, not by the generated wrapper, so that a garbled datagram is counted, not just printed */
    if (flight_decode_state(&msg, bytes, len) != 0) {
        f->decode_failures++;
        f->sup.c.rejected_states++;
        return;
    }
    cls = flight_supervisor_offer(&f->sup, msg.episode, msg.seq);
    if (flight_state_is_fresh(cls)) {       /* a rejected state is neither acted on nor answered */
        f->newest = msg;
        f->newest_recv_ns = flight_mono_ns();
        f->have_fresh = 1;
        if (cls == FLIGHT_STATE_RESTART) f->new_stream = 1;
    } else if (cls == FLIGHT_STATE_DUPLICATE && f->have_cmd && msg.seq == f->answered_seq && msg.episode == f->answered_episode) {
        f->resend = 1;
    }
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    flight_lcm_on_state_bytes((flight *)user, rbuf->data, rbuf->data_size);
}

static void on_episode(const lcm_recv_buf_t *rbuf, const char *channel, const ffm_episode_event_t *msg, void *user)
{
    flight *f = (flight *)user;
    (void)rbuf; (void)channel;
    if (msg->kind == FFM_EPISODE_EVENT_T_END) f->episodes_ended++;
}

int flight_lcm_open(flight *f)
{
    f->io.lcm = lcm_create(f->opt.url);
    if (!f->io.lcm) {
        fprintf(stderr, "ffm-flight: cannot open LCM at %s\n", f->opt.url);
        return -1;
    }
    f->io.state_sub = lcm_subscribe(f->io.lcm, f->opt.state_channel, on_state, f);
    f->io.episode_sub = ffm_episode_event_t_subscribe(f->io.lcm, "FFM_EPISODE", on_episode, f);
    if (!f->io.state_sub || !f->io.episode_sub) {
        fprintf(stderr, "ffm-flight: cannot subscribe on %s\n", f->opt.url);
        return -1;
    }
    return 0;
}

void flight_lcm_close(flight *f)
{
    if (!f->io.lcm) return;
    if (f->io.state_sub) lcm_unsubscribe(f->io.lcm, f->io.state_sub);
    if (f->io.episode_sub) ffm_episode_event_t_unsubscribe(f->io.lcm, (ffm_episode_event_t_subscription_t *)f->io.episode_sub);
    lcm_destroy(f->io.lcm);
    f->io.lcm = NULL;
}

int flight_lcm_fileno(const flight *f)
{
    return lcm_get_fileno(f->io.lcm);
}

int flight_lcm_handle(flight *f)
{
    return lcm_handle(f->io.lcm);
}

void flight_lcm_drain(flight *f)
{
    while (lcm_handle_timeout(f->io.lcm, 0) > 0) {}
}

void flight_lcm_publish_command(flight *f, const ffm_joint_command_t *cmd)
{
    if (ffm_joint_command_t_publish(f->io.lcm, f->opt.command_channel, cmd) != 0) f->publish_failures++;
}

void flight_lcm_publish_event(flight *f, const flight_transition *t, uint32_t faults, int64_t seq)
{
    ffm_runtime_event_t ev;
    char text[sizeof ev.text];   /* truncated to the message's fixed field */
    char start[32];              /* the start event says who flies, so that every log does: fits resolved-rate */
    const char *why = t->reason == FLIGHT_REASON_STALE ? "no fresh state"
                      : t->reason == (FLIGHT_REASON_STALE | FLIGHT_REASON_INVALID) ? "no valid fresh state, states rejected"
                      : t->reason == FLIGHT_REASON_CORE_FAULT ? "core refused the state"
                      : t->reason == FLIGHT_REASON_RECOVERED ? "valid fresh state" : start;
    snprintf(start, sizeof start, "start, controller %s", f->opt.controller->name);
    snprintf(text, sizeof text, "%s -> %s: %s (tick %lld, seq %lld, faults 0x%04x)",
             t->from_mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL", t->to_mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL",
             why, (long long)f->sup.c.ticks, (long long)seq, (unsigned)faults);
    memset(&ev, 0, sizeof ev);
    ev.utime = flight_wall_us();
    ev.tick = f->sup.c.ticks;
    ev.from_mode = (int8_t)t->from_mode;
    ev.to_mode = (int8_t)t->to_mode;
    ev.reason = t->reason;
    ev.fault_flags = (int32_t)faults;
    ev.state_seq = seq;
    ev.ticks_since_fresh = f->sup.ticks_since_fresh;
    memcpy(ev.text, text, strlen(text));   /* the memset left it NUL-padded; snprintf kept room for one NUL */
    if (ffm_runtime_event_t_publish(f->io.lcm, "FFM_RUNTIME_EVENT", &ev) != 0) f->publish_failures++;
    if (!f->opt.quiet) fprintf(stderr, "ffm-flight: %s\n", text);
}

void flight_lcm_publish_health(flight *f)
{
    ffm_runtime_health_t h;
    const flight_counters *c = &f->sup.c;
    memset(&h, 0, sizeof h);
    h.utime = flight_wall_us();
    h.mode = (int8_t)f->sup.mode;
#define FLIGHT_X(type, name, n) h.name = c->name;   /* every counter the message carries, from its .lcm */
    FFM_RUNTIME_HEALTH_T_COUNTERS(FLIGHT_X)
#undef FLIGHT_X
    h.compute_time_max_us = c->compute.max_us;
    h.compute_time_p99_us = flight_histogram_percentile_us(&c->compute, 0.99);
    h.tick_jitter_p50_us = flight_histogram_percentile_us(&c->jitter, 0.50);
    h.tick_jitter_p99_us = flight_histogram_percentile_us(&c->jitter, 0.99);
    h.tick_jitter_max_us = c->jitter.max_us;
    h.tick_period_last_us = f->last_period_us;
    h.policy_hash = (int64_t)f->controller_hash;
    h.state_to_command_p50_us = flight_histogram_percentile_us(&c->latency, 0.50);
    h.state_to_command_p99_us = flight_histogram_percentile_us(&c->latency, 0.99);
    h.state_to_command_p999_us = flight_histogram_percentile_us(&c->latency, 0.999);
    h.state_to_command_max_us = c->latency.max_us;
    h.compute_time_p50_us = flight_histogram_percentile_us(&c->compute, 0.50);
    h.compute_time_p999_us = flight_histogram_percentile_us(&c->compute, 0.999);
    h.tick_jitter_p999_us = flight_histogram_percentile_us(&c->jitter, 0.999);
    h.compute_budget_us = f->opt.compute_budget_ms * 1000.0;
    if (ffm_runtime_health_t_publish(f->io.lcm, "FFM_HEALTH", &h) != 0) f->publish_failures++;
}
