/* ffm-flight: the flight runtime's LCM adapter around the C99 core.
 *
 * Lockstep: answers each robot state as it arrives. Real time: a 40 Hz rate group released from absolute
 * deadlines (clock_nanosleep, TIMER_ABSTIME, CLOCK_MONOTONIC) that acts on the freshest state.
 * Modes nominal and safe (zero torque); flight_supervisor.c decides, this file does the I/O.
 * Health telemetry at a fixed rate; every mode transition is an event; SIGINT/SIGTERM end it cleanly.
 * The controller is the compiled-in policy (mlp) or a classical baseline (runtime/baselines/: pd-ik,
 * resolved-rate), flown through the very same loop, guards and supervisor. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <time.h>
#include <unistd.h>

#include <lcm/lcm.h>

#include "ffm_episode_event_t.h"
#include "ffm_joint_command_t.h"
#include "ffm_robot_state_t.h"
#include "ffm_runtime_event_t.h"
#include "ffm_runtime_health_t.h"
#include "ffm_baselines.h"
#include "ffm_lcm_url.h"
#include "ffm_policy.h"
#include "flight_input.h"
#include "flight_supervisor.h"

static const char *usage =
    "usage: ffm-flight [options]\n"
    "\n"
    "The flight runtime: reads FFM_STATE, flies the compiled-in policy or a classical baseline, publishes\n"
    "FFM_COMMAND, FFM_HEALTH and FFM_RUNTIME_EVENT over LCM.\n"
    "\n"
    "options:\n"
    "  --controller NAME         who flies (default mlp; docs/baselines.md):\n"
    "                              mlp            the compiled-in policy (exported MLP)\n"
    "                              pd-ik          saturated joint PD toward a fixed-base IK solution of the\n"
    "                                             target, solved once per episode (base motion ignored)\n"
    "                              resolved-rate  damped least squares through the generalized Jacobian\n"
    "                                             (training/baselines.py::ResolvedRate, in C)\n"
    "                            the start event names it; health's policy_hash is then the controller's\n"
    "                            CRC-32 (name, gains, URDF)\n"
    "  --mode lockstep|realtime  answer each state (default) or run a 40 Hz rate group on the freshest state\n"
    "  --rate-hz HZ              real-time rate group frequency (default 40)\n"
    "  --stale-ticks N           more than N ticks without a fresh state -> safe mode (default 2)\n"
    "  --health-hz HZ            health telemetry rate (default 4)\n"
    "  --episodes N              exit after N episode END events from the simulator (default 0: run until stopped)\n"
    "  --lcm-url URL             (default udpm://239.255.76.67:7667?ttl=0: never leaves the host). udpm:// only\n"
    "                            as udpm://A.B.C.D:PORT?ttl=0 (a multicast group, exactly ttl=0); or memq://,\n"
    "                            file://PATH (no datagram); anything else is refused (lcmtypes/ffm_lcm_url.h)\n"
    "  --state-channel NAME      channel of robot states in (default FFM_STATE)\n"
    "  --command-channel NAME    channel of joint commands out (default FFM_COMMAND)\n"
    "  --rt-priority N           run the rate group at SCHED_FIFO priority N (1-99) with memory locked\n"
    "                            (needs root or CAP_SYS_NICE; refused -> a warning, normal scheduling)\n"
    "  --quiet                   no summary on exit\n"
    "  -h, --help                this text\n";

typedef struct {
    int realtime;
    int controller;                /* FFM_CONTROLLER_* */
    double rate_hz, health_hz;
    int stale_ticks;
    long episodes;
    const char *url;
    const char *state_channel, *command_channel;
    int rt_priority;
    int quiet;
} options;

/* Everything the loop owns: caller-owned, on main's stack; the LCM callbacks get a pointer to it. */
typedef struct {
    options opt;
    lcm_t *lcm;
    ffm_runtime rt;                /* the policy (controller mlp) */
    ffm_baseline bl;               /* a classical baseline (controller pd-ik or resolved-rate) */
    uint32_t controller_hash;      /* health's policy_hash: the policy's CRC-32 or the baseline's identity */
    int new_stream;                /* a stream (re)started since the last tick: a baseline starts its episode */
    int64_t goals_reported;
    flight_supervisor sup;
    ffm_robot_state_t newest;      /* newest accepted state, not yet acted on when have_fresh */
    int have_fresh;
    int resend;                    /* lockstep: the simulator re-sent the state we answered */
    int64_t answered_seq;
    int32_t answered_episode;
    ffm_joint_command_t last_cmd;
    int have_cmd;
    int64_t decode_failures;
    int64_t episodes_ended;
    int64_t commands_published;
    double last_period_us;
    int64_t last_tick_ns;
} flight;

static int64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static int64_t wall_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void die(const char *msg, const char *arg)
{
    fprintf(stderr, "ffm-flight: %s%s\n", msg, arg ? arg : "");
    exit(2);
}

static double parse_number(const char *opt, const char *v, double lo, double hi)
{
    char *end = NULL;
    double x = strtod(v, &end);
    if (end == v || *end != '\0' || !(x >= lo && x <= hi)) {
        fprintf(stderr, "ffm-flight: %s needs a number in [%g, %g], got '%s'\n", opt, lo, hi, v);
        exit(2);
    }
    return x;
}

static options parse_options(int argc, char **argv)
{
    options o;
    int i;
    o.realtime = 0; o.controller = FFM_CONTROLLER_MLP; o.rate_hz = 40.0; o.health_hz = 4.0; o.stale_ticks = 2; o.episodes = 0;
    o.url = "udpm://239.255.76.67:7667?ttl=0"; o.quiet = 0;
    o.state_channel = "FFM_STATE"; o.command_channel = "FFM_COMMAND"; o.rt_priority = 0;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) { fputs(usage, stdout); exit(0); }
        else if (!strcmp(a, "--quiet")) { o.quiet = 1; continue; }
        if (!v) die("option needs a value (see --help): ", a);
        i++;
        if (!strcmp(a, "--mode")) {
            if (!strcmp(v, "realtime")) o.realtime = 1;
            else if (!strcmp(v, "lockstep")) o.realtime = 0;
            else die("--mode must be lockstep or realtime, got ", v);
        }
        else if (!strcmp(a, "--controller")) {
            o.controller = ffm_controller_from_name(v);
            if (o.controller < 0) die("--controller must be mlp, pd-ik or resolved-rate, got ", v);
        }
        else if (!strcmp(a, "--rate-hz")) o.rate_hz = parse_number(a, v, 1.0, 1000.0);
        else if (!strcmp(a, "--health-hz")) o.health_hz = parse_number(a, v, 0.1, 100.0);
        else if (!strcmp(a, "--stale-ticks")) o.stale_ticks = (int)parse_number(a, v, 0, 1000);
        else if (!strcmp(a, "--episodes")) o.episodes = (long)parse_number(a, v, 0, 1e9);
        else if (!strcmp(a, "--lcm-url")) o.url = v;
        else if (!strcmp(a, "--rt-priority")) o.rt_priority = (int)parse_number(a, v, 1, 99);
        else if (!strcmp(a, "--state-channel")) o.state_channel = v;
        else if (!strcmp(a, "--command-channel")) o.command_channel = v;
        else die("unknown option (see --help): ", a);
    }
    {
        char why[128];
        if (ffm_lcm_url_check(o.url, NULL, why, sizeof why) != 0) {
            fprintf(stderr, "ffm-flight: --lcm-url %s: %s\n", o.url, why);
            exit(2);
        }
    }
    return o;
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    flight *f = (flight *)user;
    ffm_robot_state_t msg;
    flight_state_class cls;
    (void)channel;
    /* decoded here, not by the generated wrapper, so that a garbled datagram is counted, not just printed */
    if (flight_decode_state(&msg, rbuf->data, rbuf->data_size) != 0) {
        f->decode_failures++;
        f->sup.c.rejected_states++;
        return;
    }
    cls = flight_supervisor_offer(&f->sup, msg.episode, msg.seq);
    if (flight_state_is_fresh(cls)) {       /* a rejected state is neither acted on nor answered */
        f->newest = msg;
        f->have_fresh = 1;
        if (cls == FLIGHT_STATE_RESTART) f->new_stream = 1;
    } else if (cls == FLIGHT_STATE_DUPLICATE && f->have_cmd && msg.seq == f->answered_seq && msg.episode == f->answered_episode) {
        f->resend = 1;
    }
}

static void on_episode(const lcm_recv_buf_t *rbuf, const char *channel, const ffm_episode_event_t *msg, void *user)
{
    flight *f = (flight *)user;
    (void)rbuf; (void)channel;
    if (msg->kind == FFM_EPISODE_EVENT_T_END) f->episodes_ended++;
}

static void publish_event(flight *f, const flight_transition *t, uint32_t faults, int64_t seq)
{
    ffm_runtime_event_t ev;
    char text[sizeof ev.text];   /* truncated to the message's fixed field */
    char start[32];              /* the start event says who flies, so that every log does: fits resolved-rate */
    const char *why = t->reason == FLIGHT_REASON_STALE ? "no fresh state"
                      : t->reason == FLIGHT_REASON_CORE_FAULT ? "core refused the state"
                      : t->reason == FLIGHT_REASON_RECOVERED ? "valid fresh state" : start;
    snprintf(start, sizeof start, "start, controller %s", ffm_controller_name(f->opt.controller));
    snprintf(text, sizeof text, "%s -> %s: %s (tick %lld, seq %lld, faults 0x%04x)",
             t->from_mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL", t->to_mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL",
             why, (long long)f->sup.c.ticks, (long long)seq, (unsigned)faults);
    memset(&ev, 0, sizeof ev);
    ev.utime = wall_us();
    ev.tick = f->sup.c.ticks;
    ev.from_mode = (int8_t)t->from_mode;
    ev.to_mode = (int8_t)t->to_mode;
    ev.reason = t->reason;
    ev.fault_flags = (int32_t)faults;
    ev.state_seq = seq;
    ev.ticks_since_fresh = f->sup.ticks_since_fresh;
    memcpy(ev.text, text, strlen(text));   /* the memset left it NUL-padded; snprintf kept room for one NUL */
    ffm_runtime_event_t_publish(f->lcm, "FFM_RUNTIME_EVENT", &ev);
    if (!f->opt.quiet) fprintf(stderr, "ffm-flight: %s\n", text);
}

static void publish_health(flight *f)
{
    ffm_runtime_health_t h;
    const flight_counters *c = &f->sup.c;
    memset(&h, 0, sizeof h);
    h.utime = wall_us();
    h.mode = (int8_t)f->sup.mode;
    h.ticks = c->ticks;
    h.cycle_slips = c->cycle_slips;
    h.states_received = c->states_received;
    h.stale_ticks = c->stale_ticks;
    h.rejected_states = c->rejected_states;
    h.duplicate_states = c->duplicate_states;
    h.sequence_gaps = c->sequence_gaps;
    h.stream_restarts = c->stream_restarts;
    h.safe_mode_ticks = c->safe_mode_ticks;
    h.safe_mode_entries = c->safe_mode_entries;
    h.core_faults = c->core_faults;
    h.compute_time_max_us = c->compute.max_us;
    h.compute_time_p99_us = flight_histogram_percentile_us(&c->compute, 0.99);
    h.tick_jitter_p50_us = flight_histogram_percentile_us(&c->jitter, 0.50);
    h.tick_jitter_p99_us = flight_histogram_percentile_us(&c->jitter, 0.99);
    h.tick_jitter_max_us = c->jitter.max_us;
    h.tick_period_last_us = f->last_period_us;
    h.policy_hash = (int64_t)f->controller_hash;
    ffm_runtime_health_t_publish(f->lcm, "FFM_HEALTH", &h);
}

static void state_to_baseline(ffm_baseline_input *in, const ffm_robot_state_t *m)
{
    memcpy(in->base_pos, m->base_pos, sizeof in->base_pos);
    memcpy(in->base_quat, m->base_quat, sizeof in->base_quat);
    memcpy(in->joint_pos, m->joint_pos, sizeof in->joint_pos);
    memcpy(in->joint_vel, m->joint_vel, sizeof in->joint_vel);
    memcpy(in->ee_pos, m->ee_pos, sizeof in->ee_pos);
    memcpy(in->ee_quat, m->ee_quat, sizeof in->ee_quat);
    memcpy(in->target_pos, m->target_pos, sizeof in->target_pos);
    memcpy(in->target_quat, m->target_quat, sizeof in->target_quat);
}

/* The controller's torque for one fresh state, and the fault bits (non-zero -> torque is zero). */
static uint32_t act(double torque[FFM_ACT_DIM], flight *f)
{
    ffm_state s;
    uint32_t faults;
    int k;
    flight_state_to_core(&s, &f->newest);
    if (f->opt.controller == FFM_CONTROLLER_MLP) {
        float u[FFM_ACT_DIM];
        faults = ffm_act(u, &f->rt, &s);
        for (k = 0; k < FFM_ACT_DIM; k++) torque[k] = (double)u[k];
    } else {
        /* The core's guard on the whole state first, whoever flies: a corrupt message is corrupt even in a
         * field this controller does not read, and safe mode must not depend on the controller. */
        float obs[FFM_OBS_DIM];
        ffm_baseline_input in;
        for (k = 0; k < FFM_ACT_DIM; k++) torque[k] = 0.0;
        faults = ffm_obs_build(obs, &s);
        if (faults != 0) return faults;
        if (f->new_stream) ffm_baseline_new_episode(&f->bl);   /* pd-ik solves its goal on this state */
        f->new_stream = 0;
        state_to_baseline(&in, &f->newest);
        faults = ffm_baseline_act(torque, &f->bl, &in);
    }
    return faults;
}

/* Once per episode, pd-ik's goal to stderr: what the IK found, so that a flight's output says it. */
static void report_goal(flight *f)
{
    const ffm_baseline *b = &f->bl;
    if (f->opt.controller != FFM_CONTROLLER_PD_IK || b->goals_solved == f->goals_reported) return;
    f->goals_reported = b->goals_solved;
    if (f->opt.quiet) return;
    fprintf(stderr, "ffm-flight: pd-ik goal q* = (%.4f, %.4f, %.4f, %.4f, %.4f, %.4f) rad, IK residual %.2g after %d "
                    "iterations (episode %d, seq %lld)\n",
            b->q_goal[0], b->q_goal[1], b->q_goal[2], b->q_goal[3], b->q_goal[4], b->q_goal[5], b->ik_residual,
            b->ik_iterations, (int)f->newest.episode, (long long)f->newest.seq);
}

/* One tick of the rate group (or one handled state in lockstep): act on the fresh state if any, let the
 * supervisor decide the mode, publish the command. */
static void run_tick(flight *f)
{
    double torque[FFM_ACT_DIM] = {0};
    uint32_t faults = 0;
    int fresh = f->have_fresh;
    int64_t seq = fresh ? f->newest.seq : f->answered_seq;
    flight_transition t;
    int64_t now = mono_ns();
    int k;
    if (f->last_tick_ns) {
        f->last_period_us = (double)(now - f->last_tick_ns) / 1000.0;
        if (f->opt.realtime) flight_histogram_add(&f->sup.c.jitter, fabs(f->last_period_us - 1e6 / f->opt.rate_hz));
    }
    f->last_tick_ns = now;
    if (fresh) {
        int64_t t0 = mono_ns();
        faults = act(torque, f);
        if (!isfinite(f->newest.sim_time)) faults |= FFM_FAULT_INPUT_NONFINITE;
        flight_histogram_add(&f->sup.c.compute, (double)(mono_ns() - t0) / 1000.0);
        f->have_fresh = 0;
        report_goal(f);
    }
    t = flight_supervisor_tick(&f->sup, fresh, faults);
    if (t.changed) publish_event(f, &t, faults, fresh ? f->newest.seq : -1);
    if (!f->sup.have_stream) return;              /* nobody to command yet */
    if (fresh) {
        f->answered_seq = f->newest.seq;
        f->answered_episode = f->newest.episode;
    } else if (f->sup.mode == FLIGHT_MODE_NOMINAL && f->have_cmd) {
        return;                                   /* within the stale limit: the simulator holds the last command */
    }
    memset(&f->last_cmd, 0, sizeof f->last_cmd);
    f->last_cmd.utime = wall_us();
    f->last_cmd.state_seq = seq;
    f->last_cmd.episode = f->answered_episode;
    f->last_cmd.mode = (int8_t)f->sup.mode;
    f->last_cmd.fault_flags = (int32_t)faults;
    for (k = 0; k < FFM_ACT_DIM; k++) {
        double u = f->sup.mode == FLIGHT_MODE_NOMINAL ? torque[k] : 0.0;
        f->last_cmd.torque[k] = isfinite(u) ? u : 0.0;   /* the core never gives non-finite; belt and braces */
    }
    f->have_cmd = 1;
    ffm_joint_command_t_publish(f->lcm, f->opt.command_channel, &f->last_cmd);
    f->commands_published++;
}

/* A flight computer runs the rate group above everything else and never pages: ask for both. */
static void request_realtime(int priority)
{
    struct sched_param sp;
    if (priority <= 0) return;
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fprintf(stderr, "ffm-flight: warning: mlockall failed (%s); memory may page\n", strerror(errno));
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        fprintf(stderr, "ffm-flight: warning: SCHED_FIFO %d refused (%s); normal scheduling\n", priority, strerror(errno));
}

static int open_signal_fd(void)
{
    sigset_t mask;
    int fd;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    if (sigprocmask(SIG_BLOCK, &mask, NULL) != 0) die("sigprocmask failed", NULL);
    fd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    if (fd < 0) die("signalfd failed", NULL);
    return fd;
}

static int stop_requested(int sfd)
{
    struct signalfd_siginfo info;
    return read(sfd, &info, sizeof info) == (ssize_t)sizeof info;
}

static void drain(flight *f)
{
    while (lcm_handle_timeout(f->lcm, 0) > 0) {}
}

static void run_realtime(flight *f, int sfd)
{
    const int64_t period = (int64_t)llround(1e9 / f->opt.rate_hz);
    const int64_t health_every = (int64_t)llround(f->opt.rate_hz / f->opt.health_hz);
    int64_t release = mono_ns();
    for (;;) {
        struct timespec ts;
        release += period;
        ts.tv_sec = (time_t)(release / 1000000000);
        ts.tv_nsec = (long)(release % 1000000000);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {}
        drain(f);
        run_tick(f);
        if (health_every > 0 && f->sup.c.ticks % health_every == 0) publish_health(f);
        if (mono_ns() > release + period) {
            /* this tick's work ended after the next release: a cycle slip; skip the missed releases */
            f->sup.c.cycle_slips++;
            while (release + period < mono_ns()) release += period;
        }
        if (stop_requested(sfd)) break;
        if (f->opt.episodes > 0 && f->episodes_ended >= f->opt.episodes) break;
    }
}

static void run_lockstep(flight *f, int sfd)
{
    /* a "tick" is a handled state; with nothing for one nominal period, the tick runs stale */
    const int idle_ms = (int)llround(1000.0 / f->opt.rate_hz);
    const int64_t health_period = (int64_t)llround(1e9 / f->opt.health_hz);
    int64_t next_health = mono_ns() + health_period;
    struct pollfd fds[2];
    fds[0].fd = lcm_get_fileno(f->lcm);
    fds[0].events = POLLIN;
    fds[1].fd = sfd;
    fds[1].events = POLLIN;
    for (;;) {
        int n = poll(fds, 2, idle_ms);
        if (n < 0 && errno != EINTR) die("poll failed", NULL);
        if (n > 0 && (fds[1].revents & POLLIN)) break;
        if (n > 0 && (fds[0].revents & POLLIN)) {
            lcm_handle(f->lcm);
            if (f->have_fresh) run_tick(f);
            else if (f->resend && f->have_cmd) {
                f->last_cmd.utime = wall_us();
                ffm_joint_command_t_publish(f->lcm, f->opt.command_channel, &f->last_cmd);
            }
            f->resend = 0;
        } else if (n == 0) {
            if (f->sup.have_stream) run_tick(f);     /* no state for a whole period: a stale tick */
        }
        if (mono_ns() >= next_health) {
            publish_health(f);
            next_health += health_period;
        }
        if (f->opt.episodes > 0 && f->episodes_ended >= f->opt.episodes) break;
    }
    (void)stop_requested(sfd);
}

static void print_summary(const flight *f)
{
    const flight_counters *c = &f->sup.c;
    char who[80];
    if (f->opt.controller == FFM_CONTROLLER_MLP)
        snprintf(who, sizeof who, "mlp, policy crc32 0x%08lx (%d-%d-%d-%d)", (unsigned long)f->controller_hash,
                 f->rt.policy->mlp.n_in, f->rt.policy->mlp.n_h1, f->rt.policy->mlp.n_h2, f->rt.policy->mlp.n_out);
    else
        snprintf(who, sizeof who, "%s, crc32 0x%08lx (name, gains, URDF)", ffm_controller_name(f->opt.controller),
                 (unsigned long)f->controller_hash);
    fprintf(stderr,
            "\nffm-flight summary (%s)\n"
            "  controller            %s\n"
            "  ticks                 %lld\n"
            "  cycle slips           %lld\n"
            "  compute time          max %.1f us, p99 %.0f us\n"
            "  tick period deviation p50 %.0f us, p99 %.0f us, max %.0f us\n"
            "  states received       %lld (accepted %lld, duplicates %lld, restarts %lld)\n"
            "  rejected states       %lld (of which undecodable %lld)\n"
            "  sequence gaps         %lld\n"
            "  stale ticks           %lld\n"
            "  core faults           %lld\n"
            "  safe mode             %lld ticks, %lld entries, now %s\n"
            "  commands published    %lld\n"
            "  episodes ended        %lld\n",
            f->opt.realtime ? "real time" : "lockstep", who,
            (long long)c->ticks, (long long)c->cycle_slips, c->compute.max_us, flight_histogram_percentile_us(&c->compute, 0.99),
            flight_histogram_percentile_us(&c->jitter, 0.5), flight_histogram_percentile_us(&c->jitter, 0.99), c->jitter.max_us,
            (long long)c->states_received, (long long)c->states_accepted, (long long)c->duplicate_states,
            (long long)c->stream_restarts, (long long)c->rejected_states, (long long)f->decode_failures,
            (long long)c->sequence_gaps, (long long)c->stale_ticks, (long long)c->core_faults,
            (long long)c->safe_mode_ticks, (long long)c->safe_mode_entries, f->sup.mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL",
            (long long)f->commands_published, (long long)f->episodes_ended);
}

int main(int argc, char **argv)
{
    flight f;   /* ~24 kB, most of it the compute-time histogram */
    uint32_t policy_faults;
    int sfd;
    lcm_subscription_t *state_sub;
    ffm_episode_event_t_subscription_t *episode_sub;
    memset(&f, 0, sizeof f);
    f.opt = parse_options(argc, argv);
    f.answered_seq = -1;
    sfd = open_signal_fd();
    if (f.opt.controller == FFM_CONTROLLER_MLP) {
        policy_faults = ffm_runtime_init(&f.rt, ffm_policy_compiled());
        if (policy_faults != 0) {
            fprintf(stderr, "ffm-flight: the compiled-in policy fails its start-up checks (faults 0x%04x): refusing to fly\n", (unsigned)policy_faults);
            return 3;
        }
        f.controller_hash = f.rt.policy->crc32;
    } else {
        /* a baseline flies: the compiled-in policy is not used, so its checks do not gate the flight */
        policy_faults = ffm_baseline_init(&f.bl, f.opt.controller, ffm_robot_model_urdf());
        if (policy_faults != 0) {
            fprintf(stderr, "ffm-flight: controller %s fails its start-up checks (faults 0x%04x): refusing to fly\n",
                    ffm_controller_name(f.opt.controller), (unsigned)policy_faults);
            return 3;
        }
        f.controller_hash = ffm_baseline_identity(&f.bl);
    }
    flight_supervisor_init(&f.sup, f.opt.stale_ticks);
    f.lcm = lcm_create(f.opt.url);
    if (!f.lcm) die("cannot open LCM at ", f.opt.url);
    state_sub = lcm_subscribe(f.lcm, f.opt.state_channel, on_state, &f);
    episode_sub = ffm_episode_event_t_subscribe(f.lcm, "FFM_EPISODE", on_episode, &f);
    if (!state_sub || !episode_sub) die("cannot subscribe on ", f.opt.url);
    {
        flight_transition t;
        t.changed = 1; t.from_mode = FLIGHT_MODE_SAFE; t.to_mode = FLIGHT_MODE_SAFE; t.reason = FLIGHT_REASON_START;
        publish_event(&f, &t, 0, -1);
    }
    request_realtime(f.opt.rt_priority);
    if (f.opt.realtime) run_realtime(&f, sfd);
    else run_lockstep(&f, sfd);
    publish_health(&f);
    if (!f.opt.quiet) print_summary(&f);
    lcm_unsubscribe(f.lcm, state_sub);
    ffm_episode_event_t_unsubscribe(f.lcm, episode_sub);
    lcm_destroy(f.lcm);
    close(sfd);
    return 0;
}
