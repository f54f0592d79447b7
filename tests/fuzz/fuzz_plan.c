/* libFuzzer harness: the plan file's parser (runtime/baselines/ffm_plan.h) on arbitrary bytes. Whatever the
 * bytes: a refusal leaves the plan all zero with a one-line message; an acceptance is a plan within every
 * bound the format states, which the tracker then flies within the torque bounds. Each input is parsed twice:
 * as it is, and with its last line replaced by the CRC-32 its other bytes have, so that mutations get past the
 * integrity check (which comes first) into the fields. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_crc32.h"
#include "ffm_plan.h"

static ffm_plan plan;                                /* 57 kB: not on the fuzzer's stack */
static char resigned[FFM_PLAN_MAX_BYTES + 32];

static void check_refused(uint32_t faults, const char *err)
{
    const unsigned char *b = (const unsigned char *)&plan;
    size_t i;
    if (faults != FFM_FAULT_PLAN) abort();
    for (i = 0; i < sizeof plan; i++)
        if (b[i] != 0) abort();                      /* never half valid */
    if (err[0] == '\0' || strchr(err, '\n') != NULL) abort();   /* one line, always something */
}

static void check_accepted(void)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[FFM_NUM_JOINTS], qn = 0.0;
    int k, j;
    if (plan.steps < 1 || plan.steps > FFM_PLAN_MAX_STEPS || fabs(plan.dt - FFM_PLAN_DT_S) > 1e-12) abort();
    if (!(plan.obstacle_radius >= 0.0 && plan.obstacle_radius <= 10.0)) abort();
    for (j = 0; j < 4; j++) qn += plan.target_quat[j] * plan.target_quat[j];
    if (!(fabs(qn - 1.0) <= 1e-12)) abort();
    for (k = 0; k < plan.steps; k++)
        for (j = 0; j < FFM_NUM_JOINTS; j++) {
            if (!(fabs(plan.tau[k][j]) <= m->effort_limit[j] + 1e-9)) abort();
            if (!(fabs(plan.q[k][j]) <= 1000.0) || !(fabs(plan.qd[k][j]) <= 20.0)) abort();
        }
    /* fly its first steps from its own start: the torque stays within the bounds */
    if (ffm_plan_tracker_init(&t, &plan, m) != 0) abort();
    memset(&in, 0, sizeof in);
    in.base_quat[0] = 1.0;
    in.ee_quat[0] = 1.0;
    memcpy(in.target_pos, plan.target_pos, sizeof in.target_pos);
    memcpy(in.target_quat, plan.target_quat, sizeof in.target_quat);
    for (k = 0; k < plan.steps && k < 3; k++) {
        uint32_t f;
        memcpy(in.joint_pos, plan.q[k], sizeof in.joint_pos);
        memcpy(in.joint_vel, plan.qd[k], sizeof in.joint_vel);
        f = ffm_plan_tracker_act(u, &t, &in, k);
        for (j = 0; j < FFM_NUM_JOINTS; j++) {
            if (!isfinite(u[j]) || fabs(u[j]) > m->effort_limit[j]) abort();
            if (f != 0 && u[j] != 0.0) abort();
        }
    }
}

static void parse(const char *text, size_t len)
{
    char err[256];
    uint32_t faults;
    memset(err, 'x', sizeof err);
    faults = ffm_plan_parse(&plan, text, len, err, sizeof err);
    if (memchr(err, '\0', sizeof err) == NULL) abort();   /* terminated */
    if (faults == 0) check_accepted();
    else check_refused(faults, err);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t body;
    int n;
    if (size > FFM_PLAN_MAX_BYTES + 1) return 0;
    parse((const char *)data, size);
    /* the same bytes, re-signed: everything up to the last line's start, then its CRC-32 line */
    body = size;
    if (body > 0 && data[body - 1] == '\n') body--;
    while (body > 0 && data[body - 1] != '\n') body--;
    memcpy(resigned, data, body);
    n = snprintf(resigned + body, sizeof resigned - body, "crc32 %08lx\n",
                 (unsigned long)ffm_crc32_bytes(0, data, body));
    if (n != 15) abort();
    parse(resigned, body + 15);
    return 0;
}
