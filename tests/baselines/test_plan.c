/* cmocka tests of the plan controller's core (runtime/baselines/ffm_plan.h): the file parser (a valid file made
 * here, each malformed field refused with a message naming its line and field, the struct zeroed on error,
 * doubles read back bit for bit) and the tracker (start check, feed-forward and feedback, hand-over to
 * hold-avoid on completion, refusal and abort, seq gaps, bounds, faults, identity). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "ffm_baselines.h"
#include "ffm_crc32.h"
#include "ffm_kinematics.h"
#include "ffm_obs_layout.h"
#include "ffm_plan.h"
#include "ffm_robot_model.h"

#define NJ FFM_NUM_JOINTS
#define TEXT_CAP 400000   /* a full plan is < 190 kB */

static char text[TEXT_CAP];    /* the tests' scratch: one plan file at a time */
static char text2[TEXT_CAP];
static ffm_plan plan, plan2;   /* 57 kB each: not on cmocka's stack */

static const double paper_target_pos[3] = {0.8, 0.0, 1.6};
static const double paper_target_quat[4] = {0.70710678118654752, 0.0, 0.70710678118654752, 0.0};

static double uniform(uint64_t *s, double lo, double hi)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return lo + (hi - lo) * (double)((*s * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

/* A plan as the writer would make it: from the paper's start (arm straight, at rest), n steps, every number
 * with all 17 digits (sines, not short decimals, so that a lossy read shows). */
static void make_plan(ffm_plan *p, int n)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    int k, j;
    memset(p, 0, sizeof *p);
    p->steps = n;
    p->dt = FFM_PLAN_DT_S;
    p->obstacle_radius = 0.12;
    memcpy(p->target_pos, paper_target_pos, sizeof p->target_pos);
    memcpy(p->target_quat, paper_target_quat, sizeof p->target_quat);
    for (k = 0; k < n; k++)
        for (j = 0; j < NJ; j++) {
            p->tau[k][j] = 0.3 * m->effort_limit[j] * sin(0.37 * k + 1.1 * j + 0.2);
            p->q[k][j] = k == 0 ? 0.0 : 0.02 * (j + 1) * sin(0.05 * k);
            p->qd[k][j] = 0.02 * (j + 1) * 0.05 / FFM_PLAN_DT_S * cos(0.05 * k) * (k == 0 ? 0.0 : 1.0);
        }
}

static size_t append(char *buf, size_t n, const char *fmt, ...)
{
    va_list ap;
    int w;
    va_start(ap, fmt);
    w = vsnprintf(buf + n, TEXT_CAP - n, fmt, ap);
    va_end(ap);
    assert_true(w >= 0 && (size_t)w < TEXT_CAP - n);
    return n + (size_t)w;
}

static size_t sign(char *buf, size_t n)
{
    return append(buf, n, "crc32 %08lx\n", (unsigned long)ffm_crc32_bytes(0, (const unsigned char *)buf, n));
}

/* The file's bytes, %.17g as the Python writer (training/plan_file.py) prints them; returns the length. */
static size_t format_plan(char *buf, const ffm_plan *p)
{
    size_t n = 0;
    int k, j;
    n = append(buf, n, "ffm-plan 1\ndt_s %.17g\nsteps %d\nobstacle_radius_m %.17g\nstart_joint_pos", p->dt, (int)p->steps,
               p->obstacle_radius);
    for (j = 0; j < NJ; j++) n = append(buf, n, " %.17g", p->q[0][j]);
    n = append(buf, n, "\ntarget_pos %.17g %.17g %.17g\ntarget_quat %.17g %.17g %.17g %.17g\n", p->target_pos[0],
               p->target_pos[1], p->target_pos[2], p->target_quat[0], p->target_quat[1], p->target_quat[2],
               p->target_quat[3]);
    for (k = 0; k < p->steps; k++) {
        n = append(buf, n, "%d", k);
        for (j = 0; j < NJ; j++) n = append(buf, n, " %.17g", p->tau[k][j]);
        for (j = 0; j < NJ; j++) n = append(buf, n, " %.17g", p->q[k][j]);
        for (j = 0; j < NJ; j++) n = append(buf, n, " %.17g", p->qd[k][j]);
        n = append(buf, n, "\n");
    }
    return sign(buf, n);
}

/* Where line `line` (1-based) starts, and its length without the '\n'. */
static size_t line_start(const char *buf, size_t len, int line, size_t *line_len)
{
    size_t i = 0, e;
    int l = 1;
    while (l < line) {
        assert_true(i < len);
        if (buf[i++] == '\n') l++;
    }
    for (e = i; e < len && buf[e] != '\n'; e++) {
    }
    *line_len = e - i;
    return i;
}

/* The file with line `line` replaced by `with` (no '\n'), the crc32 line dropped; re-signed when resign. */
static size_t edit_line(char *out, const char *in, size_t len, int line, const char *with, int resign)
{
    size_t ll, s = line_start(in, len, line, &ll), crc_len, crc_start, n;
    /* the crc32 line is the last: find it to drop it */
    for (crc_start = len - 1; crc_start > 0 && in[crc_start - 1] != '\n'; crc_start--) {
    }
    crc_len = len - crc_start;
    assert_true(s + ll < crc_start);
    memcpy(out, in, s);
    n = s;
    n = append(out, n, "%s", with);
    memcpy(out + n, in + s + ll, crc_start - (s + ll));
    n += crc_start - (s + ll);
    if (resign) return sign(out, n);
    memcpy(out + n, in + crc_start, crc_len);
    return n + crc_len;
}

/* Field `field` (0-based) of line `line` replaced by `with`, re-signed. */
static size_t edit_field(char *out, const char *in, size_t len, int line, int field, const char *with)
{
    char l[1024];
    size_t ll, s = line_start(in, len, line, &ll), i, start = 0, w = 0;
    int f = 0;
    assert_true(ll < sizeof l);
    for (i = 0; i <= ll; i++) {
        if (i == ll || in[s + i] == ' ') {
            if (f == field) {
                w = (size_t)snprintf(l, sizeof l, "%.*s%s%.*s", (int)start, in + s, with, (int)(ll - i), in + s + i);
                break;
            }
            f++;
            start = i + 1;
        }
    }
    assert_true(w > 0 && w < sizeof l);
    return edit_line(out, in, len, line, l, 1);
}

static int all_zero(const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; i++)
        if (b[i] != 0) return 0;
    return 1;
}

/* Parsing fails with FFM_FAULT_PLAN, *out left all zero, and a message holding `want`. */
static void expect_refused(const char *buf, size_t len, const char *want)
{
    char err[256];
    uint32_t f;
    memset(&plan2, 0x5a, sizeof plan2);   /* garbage in: the parser must zero all of it */
    f = ffm_plan_parse(&plan2, buf, len, err, sizeof err);
    if (f != FFM_FAULT_PLAN || strstr(err, want) == NULL)
        fail_msg("expected a refusal naming \"%s\", got faults 0x%x and \"%s\"", want, (unsigned)f, err);
    assert_true(all_zero(&plan2, sizeof plan2));
    assert_int_equal(ffm_plan_steps(&plan2), 0);
    assert_null(strchr(err, '\n'));   /* one line */
}

/* ---- the parser ---- */

static void test_parser_accepts_a_valid_file_and_reads_every_double_back(void **unused)
{
    char err[256] = "untouched";
    size_t len;
    int k;
    (void)unused;
    make_plan(&plan, 40);
    len = format_plan(text, &plan);
    assert_int_equal(ffm_plan_parse(&plan2, text, len, err, sizeof err), 0);
    assert_string_equal(err, "");
    assert_int_equal(ffm_plan_steps(&plan2), 40);
    assert_true(plan2.crc == ffm_crc32_bytes(0, (const unsigned char *)text, len - 15));
    assert_memory_equal(plan2.tau, plan.tau, sizeof plan.tau);   /* %.17g round trip: bit for bit */
    assert_memory_equal(plan2.q, plan.q, sizeof plan.q);
    assert_memory_equal(plan2.qd, plan.qd, sizeof plan.qd);
    assert_memory_equal(plan2.start_q, plan.q[0], sizeof plan2.start_q);
    assert_memory_equal(plan2.target_pos, plan.target_pos, sizeof plan.target_pos);
    assert_true(plan2.dt == FFM_PLAN_DT_S && plan2.obstacle_radius == 0.12);
    for (k = 0; k < 4; k++) assert_true(fabs(plan2.target_quat[k] - plan.target_quat[k]) <= 1e-16);
    /* the accessors */
    {
        double tau[NJ], q[NJ], qd[NJ];
        assert_int_equal(ffm_plan_step(&plan2, 39, tau, q, qd), 0);
        assert_memory_equal(tau, plan.tau[39], sizeof tau);
        assert_memory_equal(q, plan.q[39], sizeof q);
        assert_memory_equal(qd, plan.qd[39], sizeof qd);
        assert_int_equal(ffm_plan_step(&plan2, 0, NULL, NULL, qd), 0);
        assert_int_equal(ffm_plan_step(&plan2, 40, tau, q, qd), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_plan_step(&plan2, -1, tau, q, qd), FFM_FAULT_INPUT_RANGE);
        assert_int_equal(ffm_plan_step(NULL, 0, tau, q, qd), FFM_FAULT_NULL_ARG);
        assert_int_equal(ffm_plan_steps(NULL), 0);
        assert_int_equal(ffm_plan_size(), sizeof(ffm_plan));
    }
    /* a full episode, and a message buffer of none */
    make_plan(&plan, FFM_PLAN_MAX_STEPS);
    len = format_plan(text, &plan);
    assert_true(len < 200000);
    assert_int_equal(ffm_plan_parse(&plan2, text, len, NULL, 0), 0);
    assert_int_equal(ffm_plan_steps(&plan2), FFM_PLAN_MAX_STEPS);
    assert_memory_equal(plan2.tau, plan.tau, sizeof plan.tau);
}

static void test_parser_round_trips_extreme_doubles_exactly(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    uint64_t s = 0x9e3779b97f4a7c15ull;
    size_t len;
    int k, j;
    (void)unused;
    make_plan(&plan, 200);
    for (k = 1; k < 200; k++)
        for (j = 0; j < NJ; j++) {
            /* magnitudes from subnormal to the bounds, both signs, and -0 */
            const double e = uniform(&s, -320.0, 0.0);
            const double sgn = uniform(&s, -1, 1) < 0 ? -1.0 : 1.0;
            plan.tau[k][j] = sgn * m->effort_limit[j] * pow(10.0, e / 100.0) * uniform(&s, 0, 1);
            plan.q[k][j] = sgn * pow(10.0, e / 107.0) * 999.0;
            plan.qd[k][j] = k % 17 == 0 ? -0.0 : sgn * pow(10.0, e) * 19.0;
        }
    plan.tau[5][3] = m->effort_limit[3];    /* exactly at the bound is allowed */
    plan.tau[6][0] = -m->effort_limit[0];
    len = format_plan(text, &plan);
    assert_int_equal(ffm_plan_parse(&plan2, text, len, NULL, 0), 0);
    assert_memory_equal(plan2.tau, plan.tau, sizeof plan.tau);
    assert_memory_equal(plan2.q, plan.q, sizeof plan.q);
    assert_memory_equal(plan2.qd, plan.qd, sizeof plan.qd);   /* -0 stays -0 */
}

static void test_parser_refuses_each_malformed_field_naming_it(void **unused)
{
    size_t len, n;
    (void)unused;
    make_plan(&plan, 5);   /* lines: 1 magic, 2 dt, 3 steps, 4 radius, 5 start, 6 target_pos, 7 quat, 8-12 steps, 13 crc */
    len = format_plan(text, &plan);
    assert_int_equal(ffm_plan_parse(&plan2, text, len, NULL, 0), 0);   /* what every edit starts from */

    n = edit_field(text2, text, len, 1, 0, "ffm-plam");
    expect_refused(text2, n, "line 1: magic: expected 'ffm-plan', got 'ffm-plam'");
    n = edit_field(text2, text, len, 1, 1, "2");
    expect_refused(text2, n, "line 1: version: '2' is not supported");
    n = edit_line(text2, text, len, 1, "ffm-plan 1 x", 1);
    expect_refused(text2, n, "line 1: expected 'ffm-plan 1', got 3 fields");
    n = edit_field(text2, text, len, 2, 1, "0.02");
    expect_refused(text2, n, "line 2: dt_s: 0.02 is not the control period 0.025 s");
    n = edit_field(text2, text, len, 2, 1, "0.025000000002");
    expect_refused(text2, n, "line 2: dt_s: 0.025000000002");
    n = edit_field(text2, text, len, 2, 0, "dt");
    expect_refused(text2, n, "line 2: expected 'dt_s', got 'dt'");
    n = edit_field(text2, text, len, 3, 1, "0");
    expect_refused(text2, n, "line 3: steps: 0 is not in 1..400");
    n = edit_field(text2, text, len, 3, 1, "401");
    expect_refused(text2, n, "line 3: steps: 401 is not in 1..400");
    n = edit_field(text2, text, len, 3, 1, "-1");
    expect_refused(text2, n, "line 3: steps: '-1' is not a whole number");
    n = edit_field(text2, text, len, 3, 1, "05");
    expect_refused(text2, n, "line 3: steps: '05' is not a whole number");
    n = edit_field(text2, text, len, 3, 1, "5.0");
    expect_refused(text2, n, "line 3: steps: '5.0' is not a whole number");
    n = edit_field(text2, text, len, 3, 1, "6");   /* more promised than given */
    expect_refused(text2, n, "line 13: steps: the header says 6 step lines, the file has 5");
    n = edit_field(text2, text, len, 3, 1, "4");   /* fewer promised than given */
    expect_refused(text2, n, "line 12: steps: the header says 4 step lines, more follow");
    n = edit_field(text2, text, len, 4, 1, "-0.5");
    expect_refused(text2, n, "line 4: obstacle_radius_m: -0.5 is not in [0, 10] m");
    n = edit_field(text2, text, len, 5, 3, "1000.5");
    expect_refused(text2, n, "line 5: start_joint_pos q3 = 1000.5 is beyond +-1000 rad");
    n = edit_line(text2, text, len, 5, "start_joint_pos 0 0 0 0 0", 1);
    expect_refused(text2, n, "line 5: start_joint_pos: expected 6 numbers, got 5");
    n = edit_field(text2, text, len, 6, 2, "10.5");
    expect_refused(text2, n, "line 6: target_pos y = 10.5 is outside [-10, 10] m");
    n = edit_field(text2, text, len, 7, 1, "0.7072");
    expect_refused(text2, n, "line 7: target_quat: its norm");
    /* step lines */
    n = edit_field(text2, text, len, 10, 4, "3.5");
    expect_refused(text2, n, "line 10: step 2: tau4 = 3.5 exceeds the effort limit 3 Nm");
    n = edit_field(text2, text, len, 10, 1, "-6.000000002");
    expect_refused(text2, n, "line 10: step 2: tau1 = -6.000000002 exceeds the effort limit 6 Nm");
    n = edit_field(text2, text, len, 10, 14, "20.5");
    expect_refused(text2, n, "line 10: step 2: qd2 = 20.5 exceeds 20 rad/s");
    n = edit_field(text2, text, len, 10, 8, "-1e4");
    expect_refused(text2, n, "line 10: step 2: q2 = -1e4 is beyond +-1000 rad");
    n = edit_field(text2, text, len, 9, 5, "nan");
    expect_refused(text2, n, "line 9: step 1: tau5: 'nan' is not a number");
    n = edit_field(text2, text, len, 9, 5, "inf");
    expect_refused(text2, n, "line 9: step 1: tau5: 'inf' is not a number");
    n = edit_field(text2, text, len, 9, 5, "1e999");
    expect_refused(text2, n, "line 9: step 1: tau5: 1e999 is not finite");
    n = edit_field(text2, text, len, 9, 5, "abc");
    expect_refused(text2, n, "line 9: step 1: tau5: 'abc' is not a number");
    n = edit_field(text2, text, len, 9, 5, "0x1p-2");
    expect_refused(text2, n, "line 9: step 1: tau5: '0x1p-2' is not a number");
    n = edit_field(text2, text, len, 9, 5, "1.5x");
    expect_refused(text2, n, "line 9: step 1: tau5: '1.5x' is not a number");
    n = edit_field(text2, text, len, 9, 5, "1.5e");
    expect_refused(text2, n, "line 9: step 1: tau5: '1.5e' is not a number");
    n = edit_field(text2, text, len, 9, 5, "0.000000000000000000000000000000001");
    expect_refused(text2, n, "is not a number");   /* longer than any %.17g */
    n = edit_field(text2, text, len, 8, 9, "0.5");
    expect_refused(text2, n, "line 8: step 0: q3 = 0.5 is not start_joint_pos q3");
    n = edit_field(text2, text, len, 9, 0, "2");
    expect_refused(text2, n, "line 9: step index: expected 1, got '2'");
    n = edit_field(text2, text, len, 9, 0, "01");
    expect_refused(text2, n, "line 9: step index: expected 1, got '01'");
    {
        /* lines 9 and 10 swapped: out of order */
        char l9[1024], l10[1024];
        size_t a, b, sa = line_start(text, len, 9, &a), sb = line_start(text, len, 10, &b);
        (void)snprintf(l9, sizeof l9, "%.*s", (int)a, text + sa);
        (void)snprintf(l10, sizeof l10, "%.*s", (int)b, text + sb);
        n = edit_line(text2, text, len, 9, l10, 0);
        memcpy(text, text2, n);
        n = edit_line(text2, text, n, 10, l9, 1);
        expect_refused(text2, n, "line 9: step index: expected 1, got '2'");
        len = format_plan(text, &plan);
    }
    n = edit_line(text2, text, len, 11, "3 0 0 0", 1);
    expect_refused(text2, n, "line 11: step 3: expected 19 fields");
    /* spacing, blank lines and bytes */
    n = edit_line(text2, text, len, 2, "dt_s  0.025", 1);
    expect_refused(text2, n, "line 2: field 2 is empty");
    n = edit_line(text2, text, len, 2, "dt_s 0.025 ", 1);
    expect_refused(text2, n, "line 2: field 3 is empty");
    n = edit_line(text2, text, len, 2, " dt_s 0.025", 1);
    expect_refused(text2, n, "line 2: field 1 is empty");
    n = edit_line(text2, text, len, 2, "dt_s 0.025\n", 1);   /* a blank line after it */
    expect_refused(text2, n, "line 3: a blank line");
    n = edit_line(text2, text, len, 2, "dt_s 0.025\r", 1);
    expect_refused(text2, n, "line 2: byte 0x0d in column 11 is not printable ASCII (a carriage return");
    n = edit_line(text2, text, len, 4, "obstacle_radius_m\t0.12", 1);
    expect_refused(text2, n, "line 4: byte 0x09 in column 18");
    n = edit_line(text2, text, len, 3, "# steps", 1);
    expect_refused(text2, n, "line 3: expected 'steps', got '#'");
}

static void test_parser_refuses_corrupt_and_truncated_files(void **unused)
{
    size_t len, n;
    char err[256];
    (void)unused;
    make_plan(&plan, 5);
    len = format_plan(text, &plan);
    /* a wrong crc: one hex digit changed; then one digit of a torque changed, the crc kept */
    memcpy(text2, text, len);
    text2[len - 2] = text2[len - 2] == '0' ? '1' : '0';
    expect_refused(text2, len, "line 13: crc32: the file's bytes give");
    {
        size_t ll, s = line_start(text, len, 9, &ll);
        memcpy(text2, text, len);
        text2[s + ll - 1] = text2[s + ll - 1] == '1' ? '2' : '1';   /* the last digit of step 1's qd6 */
        expect_refused(text2, len, "corrupt or truncated");
    }
    memcpy(text2, text, len);
    text2[len - 3] = 'A';   /* upper case */
    expect_refused(text2, len, "crc32: '");
    /* truncated: mid-line, at a line end (the crc line lost), the final newline lost */
    {
        size_t ll, s = line_start(text, len, 10, &ll);
        expect_refused(text, s + 5, "line 10: the file does not end in a newline (truncated?)");
    }
    {
        size_t ll, s = line_start(text, len, 12, &ll);
        expect_refused(text, s + ll + 1, "line 12: expected the last line to be 'crc32'");
    }
    expect_refused(text, len - 1, "line 13: the file does not end in a newline");
    memcpy(text2, text, len);
    text2[len] = '\n';   /* a blank line after the crc */
    expect_refused(text2, len + 1, "line 14: expected the last line to be 'crc32'");
    expect_refused(text, 0, "line 1: the file is empty");
    /* just the crc line of nothing */
    n = sign(text2, 0);
    expect_refused(text2, n, "line 1: expected 'ffm-plan 1', got the crc32 line");
    /* too large: refused before a byte is read (the buffer here is smaller than the length claimed) */
    expect_refused(text, (size_t)FFM_PLAN_MAX_BYTES + 1u, "the file is 1048577 bytes, more than the 1048576");
    /* NULLs */
    assert_int_equal(ffm_plan_parse(NULL, text, len, err, sizeof err), FFM_FAULT_NULL_ARG);
    assert_non_null(strstr(err, "NULL"));
    assert_int_equal(ffm_plan_parse(&plan2, NULL, len, err, sizeof err), FFM_FAULT_NULL_ARG);
    /* a tiny message buffer is still terminated */
    memcpy(text2, text, len);
    text2[len - 2] = text2[len - 2] == '0' ? '1' : '0';
    assert_int_equal(ffm_plan_parse(&plan2, text2, len, err, 5), FFM_FAULT_PLAN);
    assert_string_equal(err, "line");
}

/* ---- the tracker ---- */

/* The plan's start as measured: base at the origin, EE where the model puts it, the plan's target. */
static ffm_baseline_input state_at(const ffm_plan *p, const double q[NJ], const double qd[NJ])
{
    ffm_baseline_input in;
    ffm_fk fk;
    memset(&in, 0, sizeof in);
    in.base_quat[0] = 1.0;
    memcpy(in.joint_pos, q, sizeof in.joint_pos);
    memcpy(in.joint_vel, qd, sizeof in.joint_vel);
    ffm_forward_kinematics(&fk, ffm_robot_model_urdf(), in.base_pos, in.base_quat, in.joint_pos);
    memcpy(in.ee_pos, fk.tcp_pos, sizeof in.ee_pos);
    memcpy(in.ee_quat, fk.tcp_quat, sizeof in.ee_quat);
    memcpy(in.target_pos, p->target_pos, sizeof in.target_pos);
    memcpy(in.target_quat, p->target_quat, sizeof in.target_quat);
    in.obstacle_pos[0] = 1.5;
    in.obstacle_pos[2] = 1.0;
    return in;
}

static void parsed_plan(int n)
{
    size_t len;
    make_plan(&plan, n);
    len = format_plan(text, &plan);
    assert_int_equal(ffm_plan_parse(&plan2, text, len, NULL, 0), 0);
}

/* hold-avoid's own torque for this state, from a controller of its own at the plan's radius */
static void hold_avoid_torque(double torque[NJ], const ffm_baseline_input *in, double radius)
{
    ffm_baseline ha;
    assert_int_equal(ffm_baseline_init(&ha, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf()), 0);
    assert_int_equal(ffm_hold_avoid_set_obstacle_radius(&ha, radius), 0);
    assert_int_equal(ffm_baseline_act(torque, &ha, in), 0);
}

static void test_tracker_flies_the_plans_torques_on_the_reference(void **unused)
{
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[NJ];
    int k;
    (void)unused;
    parsed_plan(30);
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, ffm_robot_model_urdf()), 0);
    ffm_plan_tracker_reset(&t);
    assert_int_equal(t.phase, FFM_PLAN_WAIT);
    for (k = 0; k < 30; k++) {
        in = state_at(&plan2, plan2.q[k], plan2.qd[k]);
        assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 100 + k), 0);
        assert_int_equal(t.phase, FFM_PLAN_TRACK);
        assert_memory_equal(u, plan2.tau[k], sizeof u);   /* on the reference the feedback is exactly zero */
    }
    assert_true(t.s0 == 100 && t.starts == 1 && t.steps_flown == 30 && t.transitions == 1);
    /* past the last step: completed, hold-avoid flies, exactly its own torque */
    in = state_at(&plan2, plan2.q[29], plan2.qd[29]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 130), 0);
    assert_int_equal(t.phase, FFM_PLAN_HOLD);
    assert_int_equal(t.end, FFM_PLAN_END_COMPLETED);
    assert_true(t.end_seq == 130 && t.completions == 1 && t.transitions == 2 && t.step == 30);
    {
        double h[NJ];
        hold_avoid_torque(h, &in, plan2.obstacle_radius);
        assert_memory_equal(u, h, sizeof u);
    }
    /* and it holds: a state on step 0's reference again does not restart the plan within the stream */
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 131), 0);
    assert_int_equal(t.phase, FFM_PLAN_HOLD);
    assert_true(t.steps_flown == 30);
    /* a new stream starts it again */
    ffm_plan_tracker_reset(&t);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    assert_memory_equal(u, plan2.tau[0], sizeof u);
    assert_true(t.starts == 2 && t.s0 == 0);
}

static void test_tracker_feedback_pulls_towards_the_reference(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[NJ], q[NJ], qd[NJ], jg[36], hs[36], hf[36];
    int i;
    (void)unused;
    parsed_plan(10);
    memset(plan2.tau, 0, sizeof plan2.tau);   /* the feedback alone */
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, m), 0);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    /* joint 3 0.01 rad past the reference of step 4: torque pulls it back (negative on joint 3), clamped */
    memcpy(q, plan2.q[4], sizeof q);
    memcpy(qd, plan2.qd[4], sizeof qd);
    q[2] += 0.01;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 4), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    assert_true(u[2] < -1.0);
    for (i = 0; i < NJ; i++) assert_true(fabs(u[i]) <= m->effort_limit[i]);
    /* in the linear region: exactly -H* (Kp 1e-4 e3): Kp = wn^2 = 16 */
    q[2] = plan2.q[5][2] + 1e-4;
    for (i = 0; i < NJ; i++) if (i != 2) q[i] = plan2.q[5][i];
    memcpy(qd, plan2.qd[5], sizeof qd);
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 5), 0);
    assert_int_equal(ffm_kin_free_floating(jg, hs, hf, m, in.base_pos, in.base_quat, in.joint_pos), 0);
    for (i = 0; i < NJ; i++) assert_true(fabs(u[i] - (-16.0 * 1e-4 * hs[i * 6 + 2])) <= 1e-9);
    assert_true(u[2] < 0.0 && hs[2 * 6 + 2] > 1.0);
    /* a joint rate above the reference: damped, Kd = 2 zeta wn = 8 */
    memcpy(q, plan2.q[6], sizeof q);
    memcpy(qd, plan2.qd[6], sizeof qd);
    qd[4] += 1e-3;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 6), 0);
    assert_int_equal(ffm_kin_free_floating(jg, hs, hf, m, in.base_pos, in.base_quat, in.joint_pos), 0);
    for (i = 0; i < NJ; i++) assert_true(fabs(u[i] - (-8.0 * 1e-3 * hs[i * 6 + 4])) <= 1e-9);
    /* the error is wrapped: a joint a whole turn off is on its reference */
    memcpy(q, plan2.q[7], sizeof q);
    memcpy(qd, plan2.qd[7], sizeof qd);
    q[5] += 2.0 * FFM_PI;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 7), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    for (i = 0; i < NJ; i++) assert_true(fabs(u[i]) <= 1e-9);
}

static void test_tracker_refuses_a_start_that_is_not_the_plans(void **unused)
{
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[NJ], h[NJ], q[NJ] = {0}, qd[NJ] = {0};
    (void)unused;
    parsed_plan(10);
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, ffm_robot_model_urdf()), 0);
    /* joint 3 0.21 rad from the start */
    q[2] = 0.21;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.phase, FFM_PLAN_HOLD);
    assert_int_equal(t.end, FFM_PLAN_END_REFUSED);
    assert_int_equal(t.check, FFM_PLAN_CHECK_JOINT_POS);
    assert_int_equal(t.check_joint, 2);
    assert_true(fabs(t.check_value - 0.21) < 1e-12 && t.check_limit == 1e-3);
    assert_true(t.refusals == 1 && t.starts == 0 && t.steps_flown == 0);
    hold_avoid_torque(h, &in, plan2.obstacle_radius);
    assert_memory_equal(u, h, sizeof u);
    /* it stays refused for the stream, even on the plan's start */
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1), 0);
    assert_int_equal(t.phase, FFM_PLAN_HOLD);
    /* just outside the tolerance it is refused, just inside it starts */
    ffm_plan_tracker_reset(&t);
    q[2] = 1.1e-3;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.end, FFM_PLAN_END_REFUSED);
    assert_int_equal(t.check, FFM_PLAN_CHECK_JOINT_POS);
    ffm_plan_tracker_reset(&t);
    q[2] = 0.9e-3;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    /* moving at the start */
    ffm_plan_tracker_reset(&t);
    q[2] = 0.0;
    qd[4] = -2e-3;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.end, FFM_PLAN_END_REFUSED);
    assert_int_equal(t.check, FFM_PLAN_CHECK_JOINT_VEL);
    assert_int_equal(t.check_joint, 4);
    /* another target: 0.3 m off where 1.6 m away allows 0.02 + 0.2 * 1.6 ... */
    ffm_plan_tracker_reset(&t);
    qd[4] = 0.0;
    in = state_at(&plan2, q, qd);
    in.target_pos[1] += 0.5;
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.check, FFM_PLAN_CHECK_TARGET_POS);
    assert_true(fabs(t.check_value - 0.5) < 1e-12);
    /* ... but the paper's worst noise (10 % of each EE-relative component) is the plan's target */
    ffm_plan_tracker_reset(&t);
    in = state_at(&plan2, q, qd);
    {
        int i;
        for (i = 0; i < 3; i++) in.target_pos[i] = in.ee_pos[i] + (plan2.target_pos[i] - in.ee_pos[i]) * (i == 1 ? 0.9 : 1.1);
    }
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    /* a target turned 40 deg about z is another; 20 deg is noise */
    ffm_plan_tracker_reset(&t);
    in = state_at(&plan2, q, qd);
    {
        const double rz[4] = {cos(20.0 * FFM_PI / 180.0), 0.0, 0.0, sin(20.0 * FFM_PI / 180.0)};
        ffm_quat_mul(in.target_quat, rz, plan2.target_quat);
    }
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.end, FFM_PLAN_END_REFUSED);
    assert_int_equal(t.check, FFM_PLAN_CHECK_TARGET_ROT);
    assert_true(fabs(t.check_value - 40.0 * FFM_PI / 180.0) < 1e-9);
    ffm_plan_tracker_reset(&t);
    {
        const double rz[4] = {cos(10.0 * FFM_PI / 180.0), 0.0, 0.0, sin(10.0 * FFM_PI / 180.0)};
        ffm_quat_mul(in.target_quat, rz, plan2.target_quat);
    }
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
}

static void test_tracker_aborts_on_tracking_error_or_a_moved_target(void **unused)
{
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[NJ], h[NJ], q[NJ], qd[NJ];
    (void)unused;
    parsed_plan(20);
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, ffm_robot_model_urdf()), 0);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    /* 0.09 rad off on joint 2: tracked */
    memcpy(q, plan2.q[3], sizeof q);
    memcpy(qd, plan2.qd[3], sizeof qd);
    q[1] -= 0.09;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 3), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    /* 0.13 rad: aborted, hold-avoid holds from this very act */
    memcpy(q, plan2.q[4], sizeof q);
    q[1] -= 0.13;
    in = state_at(&plan2, q, qd);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 4), 0);
    assert_int_equal(t.phase, FFM_PLAN_HOLD);
    assert_int_equal(t.end, FFM_PLAN_END_ABORTED_TRACKING);
    assert_int_equal(t.check_joint, 1);
    assert_true(fabs(t.check_value - 0.13) < 1e-12 && t.step == 4 && t.aborts == 1 && t.end_seq == 4);
    hold_avoid_torque(h, &in, plan2.obstacle_radius);
    assert_memory_equal(u, h, sizeof u);
    /* the target moving during the plan aborts it too */
    ffm_plan_tracker_reset(&t);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), 0);
    in = state_at(&plan2, plan2.q[1], plan2.qd[1]);
    in.target_pos[0] += 0.6;
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1), 0);
    assert_int_equal(t.end, FFM_PLAN_END_ABORTED_TARGET);
    assert_int_equal(t.check, FFM_PLAN_CHECK_TARGET_POS);
    /* a seq older than the start (never passed by the supervisor) is taken as corrupt */
    ffm_plan_tracker_reset(&t);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 50), 0);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 49), 0);
    assert_int_equal(t.end, FFM_PLAN_END_ABORTED_SEQ);
}

static void test_tracker_is_indexed_by_seq_and_stays_within_the_bounds(void **unused)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    ffm_plan_tracker t;
    ffm_baseline_input in;
    double u[NJ], q[NJ], qd[NJ];
    uint64_t s = 42;
    int k, i, seen_clamped = 0, seen_linear = 0;
    (void)unused;
    parsed_plan(40);
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, m), 0);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1000), 0);
    /* seq 1003 after 1000: three steps skipped, step 3 flies (the plan is indexed by time) */
    in = state_at(&plan2, plan2.q[3], plan2.qd[3]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1003), 0);
    assert_memory_equal(u, plan2.tau[3], sizeof u);
    assert_true(t.step == 3 && t.steps_flown == 2);
    /* random states near the reference, torques at the bounds: the command never leaves them */
    for (k = 0; k < 40; k++)
        for (i = 0; i < NJ; i++) plan2.tau[k][i] = (uniform(&s, -1, 1) < 0 ? -1.0 : 1.0) * m->effort_limit[i];
    for (k = 4; k < 40; k++) {
        int clamped = 0;
        for (i = 0; i < NJ; i++) {
            q[i] = plan2.q[k][i] + uniform(&s, -0.095, 0.095);
            qd[i] = plan2.qd[k][i] + uniform(&s, -0.5, 0.5);
        }
        in = state_at(&plan2, q, qd);
        assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1000 + k), 0);
        assert_int_equal(t.phase, FFM_PLAN_TRACK);
        for (i = 0; i < NJ; i++) {
            assert_true(fabs(u[i]) <= m->effort_limit[i]);
            if (fabs(u[i]) == m->effort_limit[i]) clamped = 1;
        }
        seen_clamped += clamped;
        for (i = 0; i < NJ; i++)
            if (fabs(u[i]) < m->effort_limit[i]) {
                seen_linear++;
                break;
            }
    }
    assert_true(seen_clamped > 0 && seen_linear > 0);
}

static void test_tracker_faults_and_identity(void **unused)
{
    ffm_plan_tracker t, t2;
    ffm_plan empty;
    ffm_baseline_input in;
    double u[NJ];
    uint32_t id;
    int i;
    (void)unused;
    parsed_plan(10);
    /* no plan, or a plan the parser did not make: every act faults, nothing flies */
    memset(&empty, 0, sizeof empty);
    assert_int_equal(ffm_plan_tracker_init(&t, &empty, ffm_robot_model_urdf()), FFM_FAULT_PLAN);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    u[0] = 1.0;
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), FFM_FAULT_PLAN);
    for (i = 0; i < NJ; i++) assert_true(u[i] == 0.0);
    assert_int_equal(ffm_plan_tracker_identity(&t), 0);
    assert_int_equal(ffm_plan_tracker_init(&t, NULL, ffm_robot_model_urdf()), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), FFM_FAULT_PLAN);
    assert_int_equal(ffm_plan_tracker_init(NULL, &plan2, ffm_robot_model_urdf()), FFM_FAULT_NULL_ARG);
    memcpy(&plan, &plan2, sizeof plan);
    plan.obstacle_radius = 11.0;   /* hold-avoid's setter refuses it */
    assert_int_equal(ffm_plan_tracker_init(&t, &plan, ffm_robot_model_urdf()), FFM_FAULT_PLAN);
    memcpy(&plan, &plan2, sizeof plan);
    plan.steps = 0;
    assert_int_equal(ffm_plan_tracker_init(&t, &plan, ffm_robot_model_urdf()), FFM_FAULT_PLAN);
    plan.steps = FFM_PLAN_MAX_STEPS + 1;
    assert_int_equal(ffm_plan_tracker_init(&t, &plan, ffm_robot_model_urdf()), FFM_FAULT_PLAN);
    plan.steps = plan2.steps;
    plan.dt = 0.02;
    assert_int_equal(ffm_plan_tracker_init(&t, &plan, ffm_robot_model_urdf()), FFM_FAULT_PLAN);
    /* a faulty input: its bits, zero torque, and the start check not spent on it */
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, ffm_robot_model_urdf()), 0);
    in.joint_vel[3] = NAN;
    u[0] = 1.0;
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), FFM_FAULT_INPUT_NONFINITE);
    for (i = 0; i < NJ; i++) assert_true(u[i] == 0.0);
    assert_int_equal(t.phase, FFM_PLAN_WAIT);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    in.target_quat[0] *= 1.5;
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 0), FFM_FAULT_INPUT_QUAT);
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 1), 0);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    in.base_pos[0] = 11.0;   /* out of range in TRACK: faults, stays in TRACK */
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 2), FFM_FAULT_INPUT_RANGE);
    assert_int_equal(t.phase, FFM_PLAN_TRACK);
    assert_int_equal(ffm_plan_tracker_act(NULL, &t, &in, 2), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_plan_tracker_act(u, NULL, &in, 2), FFM_FAULT_NULL_ARG);
    assert_int_equal(ffm_plan_tracker_act(u, &t, NULL, 2), FFM_FAULT_NULL_ARG);
    t.phase = 7;   /* memory that is not what the tracker wrote */
    in = state_at(&plan2, plan2.q[0], plan2.qd[0]);
    assert_int_equal(ffm_plan_tracker_act(u, &t, &in, 3), FFM_FAULT_PLAN);
    /* identity: name, gains, the plan's crc, hold-avoid's radius; the same for the same */
    assert_int_equal(ffm_plan_tracker_init(&t, &plan2, ffm_robot_model_urdf()), 0);
    assert_int_equal(ffm_plan_tracker_init(&t2, &plan2, ffm_robot_model_urdf()), 0);
    id = ffm_plan_tracker_identity(&t);
    assert_true(id != 0 && id == ffm_plan_tracker_identity(&t2));
    t2.g.wn = 4.5;
    assert_true(ffm_plan_tracker_identity(&t2) != id);
    t2.g.wn = 4.0;
    t2.g.track_q_tol = 0.2;
    assert_true(ffm_plan_tracker_identity(&t2) != id);
    memcpy(&plan, &plan2, sizeof plan);
    plan.crc ^= 1u;
    assert_int_equal(ffm_plan_tracker_init(&t2, &plan, ffm_robot_model_urdf()), 0);
    assert_true(ffm_plan_tracker_identity(&t2) != id);
    plan.crc ^= 1u;
    plan.obstacle_radius = 0.2;
    assert_int_equal(ffm_plan_tracker_init(&t2, &plan, ffm_robot_model_urdf()), 0);
    assert_true(ffm_plan_tracker_identity(&t2) != id);
    assert_true(ffm_plan_tracker_identity(NULL) == 0);
    assert_int_equal(ffm_plan_tracker_size(), sizeof(ffm_plan_tracker));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parser_accepts_a_valid_file_and_reads_every_double_back),
        cmocka_unit_test(test_parser_round_trips_extreme_doubles_exactly),
        cmocka_unit_test(test_parser_refuses_each_malformed_field_naming_it),
        cmocka_unit_test(test_parser_refuses_corrupt_and_truncated_files),
        cmocka_unit_test(test_tracker_flies_the_plans_torques_on_the_reference),
        cmocka_unit_test(test_tracker_feedback_pulls_towards_the_reference),
        cmocka_unit_test(test_tracker_refuses_a_start_that_is_not_the_plans),
        cmocka_unit_test(test_tracker_aborts_on_tracking_error_or_a_moved_target),
        cmocka_unit_test(test_tracker_is_indexed_by_seq_and_stays_within_the_bounds),
        cmocka_unit_test(test_tracker_faults_and_identity),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
