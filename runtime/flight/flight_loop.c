/* ffm-flight's loop. Lockstep: answers each robot state as it arrives. Real time: a 40 Hz rate group
 * released by the data (cf. F Prime's RateGroupDriver driven by the sensor data, cFS SCH's frame sync): the
 * arrival of a fresh state releases the tick, which acts on it at once; a watchdog deadline on CLOCK_MONOTONIC
 * (the period plus --watchdog-margin-ms after the last release, then every period) releases a stale tick when
 * no fresh state came, so the supervisor's stale/SAFE rules run on time. Modes nominal and safe (zero torque): flight_supervisor.c decides. It knows one
 * controller interface (controller.h) and the LCM adapter's functions (flight_lcm.c), nothing else. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/signalfd.h>
#include <time.h>
#include <unistd.h>

#include "ffm_faults.h"
#include "flight.h"
#include "flight_input.h"

int64_t flight_mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

int64_t flight_wall_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

/* The controller's torque for one fresh state, and the fault bits (non-zero -> torque is zero). The core's
 * guard on the whole state first, whoever flies; a new stream resets the controller on its first valid state. */
static uint32_t act(double torque[FLIGHT_TORQUE_DIM], flight *f)
{
    ffm_state s;
    float obs[FFM_OBS_DIM];
    flight_controller_input in;
    uint32_t faults;
    int k;
    for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
    flight_state_to_core(&s, &f->newest);
    faults = ffm_obs_build(obs, &s);
    if (faults != 0) return faults;
    if (f->new_stream) f->opt.controller->reset(&f->ctl);
    f->new_stream = 0;
    in.msg = &f->newest;
    in.state = &s;
    in.obs = obs;
    faults = f->opt.controller->act(&f->ctl, torque, &in);
    if (faults != 0)
        for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
    return faults;
}

/* One tick of the rate group (or one handled state in lockstep): act on the fresh state if any, let the
 * supervisor decide the mode, publish the command. */
void flight_run_tick(flight *f)
{
    double torque[FLIGHT_TORQUE_DIM] = {0};
    uint32_t faults = 0;
    int fresh = f->have_fresh;
    int64_t seq = fresh ? f->newest.seq : f->answered_seq;
    flight_transition t;
    int64_t now = flight_mono_ns();
    int k;
    if (f->last_tick_ns) {
        f->last_period_us = (double)(now - f->last_tick_ns) / 1000.0;
        if (f->opt.realtime) flight_histogram_add(&f->sup.c.jitter, fabs(f->last_period_us - 1e6 / f->opt.rate_hz));
    }
    f->last_tick_ns = now;
    if (fresh) {
        int64_t t0 = flight_mono_ns();
        faults = act(torque, f);
        if (!isfinite(f->newest.sim_time)) faults |= FFM_FAULT_INPUT_NONFINITE;
        flight_histogram_add(&f->sup.c.compute, (double)(flight_mono_ns() - t0) / 1000.0);
        f->have_fresh = 0;
        if (f->opt.controller->report) f->opt.controller->report(&f->ctl, &f->newest, f->opt.quiet);
    }
    t = flight_supervisor_tick(&f->sup, fresh, faults);
    if (t.changed) flight_lcm_publish_event(f, &t, faults, fresh ? f->newest.seq : -1);
    if (!f->sup.have_stream) return;              /* nobody to command yet */
    if (fresh) {
        f->answered_seq = f->newest.seq;
        f->answered_episode = f->newest.episode;
    } else if (f->sup.mode == FLIGHT_MODE_NOMINAL && f->have_cmd) {
        return;                                   /* within the stale limit: the simulator holds the last command */
    }
    memset(&f->last_cmd, 0, sizeof f->last_cmd);
    f->last_cmd.utime = flight_wall_us();
    f->last_cmd.state_seq = seq;
    f->last_cmd.episode = f->answered_episode;
    f->last_cmd.mode = (int8_t)f->sup.mode;
    f->last_cmd.fault_flags = (int32_t)faults;
    for (k = 0; k < FLIGHT_TORQUE_DIM; k++) {
        double u = f->sup.mode == FLIGHT_MODE_NOMINAL ? torque[k] : 0.0;
        f->last_cmd.torque[k] = isfinite(u) ? u : 0.0;   /* the core never gives non-finite; belt and braces */
    }
    f->have_cmd = 1;
    flight_lcm_publish_command(f, &f->last_cmd);
    f->commands_published++;
    if (fresh) {   /* state received -> its command published */
        double us = (double)(flight_mono_ns() - f->newest_recv_ns) / 1000.0;
        flight_histogram_add(&f->sup.c.latency, us);
        if (f->opt.realtime && us > f->opt.compute_budget_ms * 1000.0) f->sup.c.deadline_misses++;
    }
}

static int stop_requested(int sfd)
{
    struct signalfd_siginfo info;
    return read(sfd, &info, sizeof info) == (ssize_t)sizeof info;
}

/* The two descriptors both loops wait on: the LCM bus (fds[0]) and the stop signal's signalfd (fds[1]). */
static void watch_bus_and_signal(struct pollfd fds[2], const flight *f, int sfd)
{
    fds[0].fd = flight_lcm_fileno(f);
    fds[0].events = POLLIN;
    fds[1].fd = sfd;
    fds[1].events = POLLIN;
}

/* poll(fds, 2, timeout_ms); a failure other than EINTR ends the runtime (exit 2). */
static int poll_or_exit(struct pollfd fds[2], int timeout_ms)
{
    int n = poll(fds, 2, timeout_ms);
    if (n < 0 && errno != EINTR) {
        fprintf(stderr, "ffm-flight: poll failed (%s)\n", strerror(errno));
        exit(2);
    }
    return n;
}

void flight_run_realtime(flight *f, int sfd)
{
    const int64_t period = (int64_t)llround(1e9 / f->opt.rate_hz);
    const int64_t margin = (int64_t)llround(f->opt.watchdog_margin_ms * 1e6);
    const int64_t health_every = (int64_t)llround(f->opt.rate_hz / f->opt.health_hz);
    int64_t watchdog = flight_mono_ns() + period + margin;
    struct pollfd fds[2];
    watch_bus_and_signal(fds, f, sfd);
    for (;;) {
        int64_t release, left = watchdog - flight_mono_ns();
        int n = 0;
        if (left > 0) {
            /* poll returns at once on a datagram (the release); its millisecond timeout only bounds the
             * watchdog, rounded up (an early return loops) */
            n = poll_or_exit(fds, (int)((left + 999999) / 1000000));
            if (n > 0 && (fds[1].revents & POLLIN)) break;
        }
        if (n > 0 && (fds[0].revents & POLLIN)) {
            flight_lcm_drain(f);              /* every pending datagram: a fresh state releases the tick */
            if (!f->have_fresh) continue;     /* events, duplicates, rejected states: no release */
            release = f->newest_recv_ns;
            watchdog = release + period + margin;
        } else if (flight_mono_ns() >= watchdog) {
            release = watchdog;               /* no fresh state within the period (+ margin): a stale tick */
            watchdog += period;
            f->sup.c.watchdog_ticks++;
        } else {
            continue;                         /* EINTR */
        }
        flight_run_tick(f);
        if (health_every > 0 && f->sup.c.ticks % health_every == 0) flight_lcm_publish_health(f);
        if (flight_mono_ns() > release + period) {
            /* this tick's work ended after the next nominal release: a cycle slip */
            f->sup.c.cycle_slips++;
            while (watchdog < flight_mono_ns()) watchdog += period;   /* skip the missed watchdog releases */
        }
        if (stop_requested(sfd)) break;
        if (f->opt.episodes > 0 && f->episodes_ended >= f->opt.episodes) break;
    }
}

void flight_run_lockstep(flight *f, int sfd)
{
    /* a "tick" is a handled state; with nothing for one nominal period, the tick runs stale */
    const int idle_ms = (int)llround(1000.0 / f->opt.rate_hz);
    const int64_t health_period = (int64_t)llround(1e9 / f->opt.health_hz);
    int64_t next_health = flight_mono_ns() + health_period;
    struct pollfd fds[2];
    watch_bus_and_signal(fds, f, sfd);
    for (;;) {
        int n = poll_or_exit(fds, idle_ms);
        if (n > 0 && (fds[1].revents & POLLIN)) break;
        if (n > 0 && (fds[0].revents & POLLIN)) {
            flight_lcm_handle(f);
            if (f->have_fresh) flight_run_tick(f);
            else if (f->resend && f->have_cmd) {
                f->last_cmd.utime = flight_wall_us();
                flight_lcm_publish_command(f, &f->last_cmd);
            }
            f->resend = 0;
        } else if (n == 0) {
            if (f->sup.have_stream) flight_run_tick(f);     /* no state for a whole period: a stale tick */
        }
        if (flight_mono_ns() >= next_health) {
            flight_lcm_publish_health(f);
            next_health += health_period;
        }
        if (f->opt.episodes > 0 && f->episodes_ended >= f->opt.episodes) break;
    }
    (void)stop_requested(sfd);
}
