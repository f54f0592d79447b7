/* ffm-flight: the flight runtime, main and options. Reads FFM_STATE over LCM, flies a controller
 * (controller.h: the compiled-in policy or a classical baseline) through one loop (flight_loop.c), one
 * supervisor (flight_supervisor.c) and one LCM adapter (flight_lcm.c). Health telemetry at a fixed rate;
 * every mode transition is an event; SIGINT/SIGTERM end it cleanly. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include "ffm_lcm_url.h"
#include "ffm_plan.h"
#include "ffm_policy.h"
#include "flight.h"

static const char usage_head[] =
    "usage: ffm-flight [options]\n"
    "\n"
    "The flight runtime: reads FFM_STATE, flies the compiled-in policy or a classical baseline, publishes\n"
    "FFM_COMMAND, FFM_HEALTH and FFM_RUNTIME_EVENT over LCM.\n"
    "\n"
    "options:\n"
    "  --controller NAME         who flies (default: the compiled-in policy, mlp, or mlp-rate when it commands\n"
    "                            joint rates; docs/baselines.md):\n";

static const char usage_tail[] =
    "                            the start event names it; health's policy_hash is then the controller's\n"
    "                            CRC-32 (name, gains, URDF)\n"
    "  --obstacle-radius M       the obstacle's radius in m, for hold-avoid, mlp-hold and mlp-rate (the bus carries\n"
    "                            its centre only; default 0.2, the task distribution's largest); refused for another\n"
    "                            controller\n"
    "                            (plan's hold-avoid takes the radius its plan file was made with)\n"
    "  --plan FILE               the plan file --controller plan flies (and needs; refused for another\n"
    "                            controller): checked whole before anything starts (runtime/baselines/ffm_plan.h)\n"
    "  --mode lockstep|realtime  answer each state (default) or run a 40 Hz rate group on the freshest state\n"
    "  --rate-hz HZ              real-time rate group frequency (default 40); the arrival of a fresh state\n"
    "                            releases the tick (data-driven), a watchdog releases a stale one\n"
    "  --watchdog-margin-ms MS   real time: no fresh state within the period + MS -> a stale tick, then one every\n"
    "                            period (the supervisor's --stale-ticks rule) (default 10)\n"
    "  --compute-budget-ms MS    a fresh state whose command is published more than MS after it arrived is a\n"
    "                            deadline miss (counted; real time) (default 5, as ffsim-node's)\n"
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
    "  --check                   run the start-up checks (the compiled-in policy's CRC-32, layout and shape; the\n"
    "                            controller's) and exit: 0 when they pass, 3 when not; opens no LCM\n"
    "  --quiet                   no summary on exit\n"
    "  -h, --help                this text\n";

static void print_usage(FILE *out)
{
    int i;
    fputs(usage_head, out);
    for (i = 0; i < flight_controller_count(); i++) fputs(flight_controller_at(i)->help, out);
    fputs(usage_tail, out);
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

static void bad_controller(const char *v)
{
    int i, n = flight_controller_count();
    fprintf(stderr, "ffm-flight: --controller must be ");
    for (i = 0; i < n; i++)
        fprintf(stderr, "%s%s", flight_controller_at(i)->name, i + 2 < n ? ", " : i + 1 < n ? " or " : "");
    fprintf(stderr, ", got %s\n", v);
    exit(2);
}

static flight_options parse_options(int argc, char **argv, int *check_only)
{
    flight_options o;
    int i;
    o.realtime = 0; o.controller = NULL; o.rate_hz = 40.0; o.health_hz = 4.0; o.stale_ticks = 2; o.episodes = 0;
    o.url = "udpm://239.255.76.67:7667?ttl=0"; o.quiet = 0;
    o.state_channel = "FFM_STATE"; o.command_channel = "FFM_COMMAND"; o.rt_priority = 0;
    o.compute_budget_ms = 5.0; o.watchdog_margin_ms = 10.0; o.obstacle_radius_m = -1.0; o.plan_path = NULL;
    *check_only = 0;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            print_usage(stdout);
            if (fflush(stdout) != 0 || ferror(stdout)) { fprintf(stderr, "ffm-flight: cannot write the help to stdout\n"); exit(2); }
            exit(0);
        }
        else if (!strcmp(a, "--quiet")) { o.quiet = 1; continue; }
        else if (!strcmp(a, "--check")) { *check_only = 1; continue; }
        if (!v) die("option needs a value (see --help): ", a);
        i++;
        if (!strcmp(a, "--mode")) {
            if (!strcmp(v, "realtime")) o.realtime = 1;
            else if (!strcmp(v, "lockstep")) o.realtime = 0;
            else die("--mode must be lockstep or realtime, got ", v);
        }
        else if (!strcmp(a, "--controller")) {
            o.controller = flight_controller_find(v);
            if (o.controller == NULL) bad_controller(v);
        }
        else if (!strcmp(a, "--rate-hz")) o.rate_hz = parse_number(a, v, 1.0, 1000.0);
        else if (!strcmp(a, "--health-hz")) o.health_hz = parse_number(a, v, 0.1, 100.0);
        else if (!strcmp(a, "--stale-ticks")) o.stale_ticks = (int)parse_number(a, v, 0, 1000);
        else if (!strcmp(a, "--episodes")) o.episodes = (long)parse_number(a, v, 0, 1e9);
        else if (!strcmp(a, "--lcm-url")) o.url = v;
        else if (!strcmp(a, "--compute-budget-ms")) o.compute_budget_ms = parse_number(a, v, 0.001, 1000.0);
        else if (!strcmp(a, "--watchdog-margin-ms")) o.watchdog_margin_ms = parse_number(a, v, 0.0, 1000.0);
        else if (!strcmp(a, "--obstacle-radius")) o.obstacle_radius_m = parse_number(a, v, 0.0, 10.0);
        else if (!strcmp(a, "--rt-priority")) o.rt_priority = (int)parse_number(a, v, 1, 99);
        else if (!strcmp(a, "--plan")) o.plan_path = v;
        else if (!strcmp(a, "--state-channel")) o.state_channel = v;
        else if (!strcmp(a, "--command-channel")) o.command_channel = v;
        else die("unknown option (see --help): ", a);
    }
    if (o.controller == NULL)   /* the compiled-in policy flies, by the controller for what it commands */
        o.controller = ffm_policy_compiled()->action != FFM_ACTION_TORQUE ? &flight_controller_mlp_rate
                                                                         : &flight_controller_mlp;
    {
        char why[128];
        if (ffm_lcm_url_check(o.url, NULL, why, sizeof why) != 0) {
            fprintf(stderr, "ffm-flight: --lcm-url %s: %s\n", o.url, why);
            exit(2);
        }
    }
    return o;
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

static void print_summary(const flight *f)
{
    const flight_counters *c = &f->sup.c;
    char who[160];
    f->opt.controller->describe(&f->ctl, f->controller_hash, who, sizeof who);
    fprintf(stderr,
            "\nffm-flight summary (%s)\n"
            "  controller            %s\n"
            "  ticks                 %lld\n"
            "  cycle slips           %lld\n"
            "  compute time          max %.1f us, p99 %.0f us\n"
            "  tick period deviation p50 %.0f us, p99 %.0f us, max %.0f us\n"
            "  state -> command      p50 %.0f us, p99 %.0f us, p99.9 %.0f us, max %.0f us over %lld\n"
            "  compute percentiles   p50 %.0f us, p99.9 %.0f us\n"
            "  deadline misses       %lld (budget %.3f ms); watchdog ticks %lld\n"
            "  states received       %lld (accepted %lld, duplicates %lld, restarts %lld)\n"
            "  rejected states       %lld (of which undecodable %lld)\n"
            "  rejected as forged    %lld sequence jumps, %lld of another episode\n"
            "  sequence gaps         %lld\n"
            "  resyncs               %lld\n"
            "  stale ticks           %lld\n"
            "  core faults           %lld\n"
            "  safe mode             %lld ticks, %lld entries, now %s\n"
            "  commands published    %lld\n"
            "  publish failures      %lld\n"
            "  episodes ended        %lld\n",
            f->opt.realtime ? "real time" : "lockstep", who,
            (long long)c->ticks, (long long)c->cycle_slips, c->compute.max_us, flight_histogram_percentile_us(&c->compute, 0.99),
            flight_histogram_percentile_us(&c->jitter, 0.5), flight_histogram_percentile_us(&c->jitter, 0.99), c->jitter.max_us,
            flight_histogram_percentile_us(&c->latency, 0.5), flight_histogram_percentile_us(&c->latency, 0.99),
            flight_histogram_percentile_us(&c->latency, 0.999), c->latency.max_us, (long long)c->latency.count,
            flight_histogram_percentile_us(&c->compute, 0.5), flight_histogram_percentile_us(&c->compute, 0.999),
            (long long)c->deadline_misses, f->opt.compute_budget_ms, (long long)c->watchdog_ticks,
            (long long)c->states_received, (long long)c->states_accepted, (long long)c->duplicate_states,
            (long long)c->stream_restarts, (long long)c->rejected_states, (long long)f->decode_failures,
            (long long)c->sequence_jumps, (long long)c->other_episode_states,
            (long long)c->sequence_gaps, (long long)c->resyncs, (long long)c->stale_ticks, (long long)c->core_faults,
            (long long)c->safe_mode_ticks, (long long)c->safe_mode_entries, f->sup.mode == FLIGHT_MODE_SAFE ? "SAFE" : "NOMINAL",
            (long long)f->commands_published, (long long)f->publish_failures, (long long)f->episodes_ended);
}

/* The compiled-in policy's integrity (CRC-32 of its weights, layout, shape) gates every controller: a binary
 * whose policy data is corrupt is corrupt, whoever flies. Refused before LCM is opened: nothing subscribes,
 * nothing is published, the launcher sees the exit status at once. */
static int check_compiled_policy(void)
{
    uint32_t faults = ffm_policy_check(ffm_policy_compiled());
    if (faults == 0) return 0;
    fprintf(stderr, "ffm-flight: the compiled-in policy fails its integrity check (faults 0x%04x:%s%s%s): refusing to start\n",
            (unsigned)faults, faults & FFM_FAULT_POLICY_CRC ? " weights checksum mismatch" : "",
            faults & FFM_FAULT_POLICY_LAYOUT ? " layout mismatch" : "",
            faults & FFM_FAULT_POLICY_SHAPE ? " bad shape or constants" : "");
    return -1;
}

/* --plan FILE into the controller, before anything starts: the whole file read (at most FFM_PLAN_MAX_BYTES,
 * every read checked) and parsed; 0, or -1 with a message naming the file and what is wrong in it. */
static int load_plan(flight *f)
{
    /* static, not on main's stack: 1 MiB. Written once here, at start-up before any thread exists, and read by
     * nothing after (the controller keeps its parsed copy); the one object of static storage ffm-flight writes. */
    static char text[FFM_PLAN_MAX_BYTES + 1];
    char err[256];
    size_t n;
    int failed;
    FILE *in = fopen(f->opt.plan_path, "rb");
    if (in == NULL) {
        fprintf(stderr, "ffm-flight: --plan %s: cannot open it (%s)\n", f->opt.plan_path, strerror(errno));
        return -1;
    }
    errno = 0;
    n = fread(text, 1, sizeof text, in);   /* one byte more than a plan may have: a larger file shows */
    failed = ferror(in) ? (errno != 0 ? errno : EIO) : 0;   /* e.g. EISDIR: fopen opens a directory */
    if (fclose(in) != 0 && failed == 0) failed = errno != 0 ? errno : EIO;
    if (failed != 0) {
        fprintf(stderr, "ffm-flight: --plan %s: cannot read it (%s)\n", f->opt.plan_path, strerror(failed));
        return -1;
    }
    if (n > FFM_PLAN_MAX_BYTES) {
        fprintf(stderr, "ffm-flight: --plan %s: larger than the %d bytes a plan may have\n", f->opt.plan_path,
                FFM_PLAN_MAX_BYTES);
        return -1;
    }
    if (f->opt.controller->set_plan(&f->ctl, text, n, err, sizeof err, &f->controller_hash) != 0) {
        fprintf(stderr, "ffm-flight: --plan %s: %s\n", f->opt.plan_path, err);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    /* ~124 kB (126,872 B on x86-64), most of it the controller's storage (64 KiB: plan's plan and tracker) and
     * the three timing histograms. On main's stack (8 MiB by default): the frame lives as long as the process,
     * and the deepest act path (plan's hold-avoid) adds about 11 kB (docs/baselines.md) */
    flight f;
    uint32_t faults;
    int sfd, check_only;
    memset(&f, 0, sizeof f);
    f.opt = parse_options(argc, argv, &check_only);
    f.answered_seq = -1;
    if (check_compiled_policy() != 0) return 3;
    faults = f.opt.controller->init(&f.ctl, &f.controller_hash);
    if (faults != 0) {
        const int rate_policy = ffm_policy_compiled()->action != FFM_ACTION_TORQUE;
        if ((f.opt.controller == &flight_controller_mlp || f.opt.controller == &flight_controller_mlp_hold) && rate_policy)
            fprintf(stderr, "ffm-flight: the compiled-in policy commands joint rates (FFM_POLICY_ACTION %d), not torques: "
                            "fly it with --controller mlp-rate\n", ffm_policy_compiled()->action);
        else if (f.opt.controller == &flight_controller_mlp_rate && !rate_policy)
            fprintf(stderr, "ffm-flight: controller mlp-rate flies joint-rate policies; the compiled-in one commands torques "
                            "(FFM_POLICY_ACTION 0): fly it with --controller mlp or mlp-hold\n");
        else if (f.opt.controller == &flight_controller_mlp_rate)
            fprintf(stderr, "ffm-flight: controller mlp-rate fails its start-up checks (the compiled-in policy, its rate "
                            "scale or hold-avoid; faults 0x%04x): refusing to fly\n", (unsigned)faults);
        else if (f.opt.controller == &flight_controller_mlp)
            fprintf(stderr, "ffm-flight: the compiled-in policy fails its start-up checks (faults 0x%04x): refusing to fly\n", (unsigned)faults);
        else if (f.opt.controller == &flight_controller_mlp_hold)
            fprintf(stderr, "ffm-flight: controller mlp-hold fails its start-up checks (the compiled-in policy or hold-avoid; "
                            "faults 0x%04x): refusing to fly\n", (unsigned)faults);
        else
            fprintf(stderr, "ffm-flight: controller %s fails its start-up checks (faults 0x%04x): refusing to fly\n",
                    f.opt.controller->name, (unsigned)faults);
        return 3;
    }
    if (f.opt.obstacle_radius_m >= 0.0) {
        if (f.opt.controller->set_plan != NULL) {
            /* the plan was made (and checked in the simulator) with hold-avoid at the file's radius after it */
            fprintf(stderr, "ffm-flight: --obstacle-radius: controller %s takes the radius from its plan file "
                            "(obstacle_radius_m)\n", f.opt.controller->name);
            return 2;
        }
        if (f.opt.controller->set_obstacle_radius == NULL) {
            fprintf(stderr, "ffm-flight: --obstacle-radius: controller %s does not use an obstacle radius\n",
                    f.opt.controller->name);
            return 2;
        }
        if (f.opt.controller->set_obstacle_radius(&f.ctl, f.opt.obstacle_radius_m, &f.controller_hash) != 0) {
            fprintf(stderr, "ffm-flight: --obstacle-radius %g refused by controller %s\n", f.opt.obstacle_radius_m,
                    f.opt.controller->name);
            return 2;
        }
    }
    if (f.opt.plan_path != NULL && f.opt.controller->set_plan == NULL) {
        fprintf(stderr, "ffm-flight: --plan: controller %s flies no plan (only --controller plan does)\n",
                f.opt.controller->name);
        return 2;
    }
    if (f.opt.controller->set_plan != NULL) {
        if (f.opt.plan_path == NULL) {
            fprintf(stderr, "ffm-flight: --controller %s needs --plan FILE\n", f.opt.controller->name);
            return 2;
        }
        if (load_plan(&f) != 0) return 2;
    }
    if (check_only) {
        printf("ffm-flight: controller %s and the compiled-in policy pass their start-up checks\n", f.opt.controller->name);
        if (fflush(stdout) != 0 || ferror(stdout)) {
            fprintf(stderr, "ffm-flight: cannot write to stdout (%s)\n", strerror(errno));
            return 2;
        }
        return 0;
    }
    sfd = open_signal_fd();
    flight_supervisor_init(&f.sup, f.opt.stale_ticks);
    /* before LCM is opened: its receive thread (udpm) is created then and inherits the policy; a thread
     * left at normal priority would put a loaded machine's scheduling back between the state and the tick */
    request_realtime(f.opt.rt_priority);
    if (flight_lcm_open(&f) != 0) return 2;
    {
        flight_transition t;
        t.changed = 1; t.from_mode = FLIGHT_MODE_SAFE; t.to_mode = FLIGHT_MODE_SAFE; t.reason = FLIGHT_REASON_START;
        flight_lcm_publish_event(&f, &t, 0, -1);
    }
    if (f.opt.realtime) flight_run_realtime(&f, sfd);
    else flight_run_lockstep(&f, sfd);
    flight_lcm_publish_health(&f);
    if (!f.opt.quiet) print_summary(&f);
    flight_lcm_close(&f);
    close(sfd);
    return 0;
}
