/* Controller plan: a trajectory planned on the ground (--plan FILE, format in runtime/baselines/ffm_plan.h),
 * tracked (feed-forward torque plus feedback through H*), then held by hold-avoid; hold-avoid also flies when
 * the plan is refused at the start or aborted. The plan lives in the controller's storage: parsed once at
 * start-up, read-only in flight. */
#include "controller_baseline.h"

#include <stdio.h>
#include <string.h>

#include "ffm_plan.h"

typedef struct {
    ffm_plan plan;              /* 57,728 B */
    ffm_plan_tracker tr;        /* its pointer to plan stays valid: both live in the same storage, never moved */
    int have_plan;
    int64_t reported;           /* tr.transitions already reported on stderr */
} flight_plan_state;

FLIGHT_STATIC_ASSERT(sizeof(flight_plan_state) <= sizeof(flight_controller_storage), plan_state_fits);

static flight_plan_state *plan_state(flight_controller_storage *st) { return (flight_plan_state *)(void *)st->bytes; }

static uint32_t plan_init(flight_controller_storage *st, uint32_t *identity)
{
    flight_plan_state *s = plan_state(st);
    memset(s, 0, sizeof *s);
    /* nothing to fly yet: ffm-flight refuses to start until set_plan took one ("--controller plan needs --plan") */
    *identity = 0;
    return 0;
}

static uint32_t plan_set(flight_controller_storage *st, const char *text, size_t len, char *err, size_t err_cap,
                         uint32_t *identity)
{
    flight_plan_state *s = plan_state(st);
    uint32_t faults = ffm_plan_parse(&s->plan, text, len, err, err_cap);
    s->have_plan = 0;
    if (faults == 0) {
        faults = ffm_plan_tracker_init(&s->tr, &s->plan, ffm_robot_model_urdf());
        if (faults != 0 && err != NULL && err_cap > 0)
            (void)snprintf(err, err_cap, "the tracker refuses the plan (faults 0x%04x)", (unsigned)faults);
    }
    if (faults != 0) return faults;
    s->have_plan = 1;
    s->reported = 0;
    *identity = ffm_plan_tracker_identity(&s->tr);
    return 0;
}

static void plan_reset(flight_controller_storage *st)
{
    ffm_plan_tracker_reset(&plan_state(st)->tr);   /* a new stream: the start check again */
}

static uint32_t plan_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_plan_state *s = plan_state(st);
    ffm_baseline_input bin;
    if (!s->have_plan) {
        int k;
        for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
        return FFM_FAULT_PLAN;
    }
    flight_baseline_input_from_state(&bin, in->msg);
    return ffm_plan_tracker_act(torque, &s->tr, &bin, in->msg->seq);
}

static const char *joint_word(int j, char *buf, size_t cap)
{
    (void)snprintf(buf, cap, "joint %d", j + 1);
    return buf;
}

/* One line at each phase change: started, completed, refused (why), aborted (why). */
static void plan_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    flight_plan_state *s = plan_state(st);
    const ffm_plan_tracker *t = &s->tr;
    char j[24];   /* "joint " and any int */
    (void)m;
    if (!s->have_plan || t->transitions == s->reported) return;
    s->reported = t->transitions;
    if (quiet) return;
    if (t->phase == FFM_PLAN_TRACK) {
        fprintf(stderr, "ffm-flight: plan: started at seq %lld (%d steps, crc %08lx)\n", (long long)t->s0,
                (int)s->plan.steps, (unsigned long)s->plan.crc);
        return;
    }
    if (t->phase != FFM_PLAN_HOLD) return;
    switch (t->end) {
    case FFM_PLAN_END_COMPLETED:
        fprintf(stderr, "ffm-flight: plan: completed at seq %lld after its %d steps, hold-avoid holds\n",
                (long long)t->end_seq, (int)s->plan.steps);
        break;
    case FFM_PLAN_END_REFUSED:
        if (t->check == FFM_PLAN_CHECK_JOINT_POS)
            fprintf(stderr, "ffm-flight: plan: refused at start (seq %lld): %s is %.3g rad from the plan's start (at most "
                            "%g); hold-avoid flies\n",
                    (long long)t->end_seq, joint_word(t->check_joint, j, sizeof j), t->check_value, t->check_limit);
        else if (t->check == FFM_PLAN_CHECK_JOINT_VEL)
            fprintf(stderr, "ffm-flight: plan: refused at start (seq %lld): %s moves at %.3g rad/s (the plan starts at "
                            "rest, at most %g); hold-avoid flies\n",
                    (long long)t->end_seq, joint_word(t->check_joint, j, sizeof j), t->check_value, t->check_limit);
        else if (t->check == FFM_PLAN_CHECK_TARGET_POS)
            fprintf(stderr, "ffm-flight: plan: refused at start (seq %lld): the measured target is %.3g m from the plan's "
                            "(at most %.3g m here); hold-avoid flies\n",
                    (long long)t->end_seq, t->check_value, t->check_limit);
        else
            fprintf(stderr, "ffm-flight: plan: refused at start (seq %lld): the measured target is turned %.3g deg from "
                            "the plan's (at most %.3g); hold-avoid flies\n",
                    (long long)t->end_seq, t->check_value * 180.0 / FFM_PI, t->check_limit * 180.0 / FFM_PI);
        break;
    case FFM_PLAN_END_ABORTED_TRACKING:
        fprintf(stderr, "ffm-flight: plan: aborted at step %lld (seq %lld): %s tracking error %.3g rad (at most %g); "
                        "hold-avoid holds\n",
                (long long)t->step, (long long)t->end_seq, joint_word(t->check_joint, j, sizeof j), t->check_value,
                t->check_limit);
        break;
    case FFM_PLAN_END_ABORTED_TARGET:
        if (t->check == FFM_PLAN_CHECK_TARGET_POS)
            fprintf(stderr, "ffm-flight: plan: aborted at step %lld (seq %lld): the measured target is %.3g m from the "
                            "plan's (at most %.3g m here); hold-avoid holds\n",
                    (long long)t->step, (long long)t->end_seq, t->check_value, t->check_limit);
        else
            fprintf(stderr, "ffm-flight: plan: aborted at step %lld (seq %lld): the measured target is turned %.3g deg "
                            "from the plan's (at most %.3g); hold-avoid holds\n",
                    (long long)t->step, (long long)t->end_seq, t->check_value * 180.0 / FFM_PI,
                    t->check_limit * 180.0 / FFM_PI);
        break;
    default:
        fprintf(stderr, "ffm-flight: plan: aborted at seq %lld (seq before the plan's start %lld); hold-avoid holds\n",
                (long long)t->end_seq, (long long)t->s0);
        break;
    }
}

static void plan_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_plan_state *s = (const flight_plan_state *)(const void *)st->bytes;
    if (!s->have_plan) {
        snprintf(out, cap, "plan (no plan loaded)");
        return;
    }
    snprintf(out, cap, "plan (%d steps, crc %08lx, then hold-avoid r=%g m), crc32 0x%08lx (name, gains, plan, URDF)",
             (int)s->plan.steps, (unsigned long)s->plan.crc, s->tr.hold.ha.obstacle_radius, (unsigned long)identity);
}

const flight_controller flight_controller_plan = {
    "plan",
    "                              plan           a trajectory planned on the ground (--plan FILE: torques and\n"
    "                                             the joint states they lead through), tracked, then held by\n"
    "                                             hold-avoid at the file's obstacle radius; hold-avoid also flies\n"
    "                                             when the start is not the plan's (docs/baselines.md, plan)\n",
    plan_init, plan_reset, plan_act, plan_report, plan_describe, NULL, plan_set,
};
