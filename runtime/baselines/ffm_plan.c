/* The plan file's parser and the plan tracker (ffm_plan.h has the format and the behaviour). */
#include "ffm_plan.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_crc32.h"
#include "ffm_kinematics.h"
#include "ffm_obs.h"

#define NJ FFM_NUM_JOINTS

/* The layout the header documents for ctypes readers: a field moved or a padding byte added stops the build. */
typedef char ffm_plan_offset_steps[(offsetof(ffm_plan, steps) == 0) ? 1 : -1];
typedef char ffm_plan_offset_crc[(offsetof(ffm_plan, crc) == 4) ? 1 : -1];
typedef char ffm_plan_offset_dt[(offsetof(ffm_plan, dt) == 8) ? 1 : -1];
typedef char ffm_plan_offset_radius[(offsetof(ffm_plan, obstacle_radius) == 16) ? 1 : -1];
typedef char ffm_plan_offset_start_q[(offsetof(ffm_plan, start_q) == 24) ? 1 : -1];
typedef char ffm_plan_offset_target_pos[(offsetof(ffm_plan, target_pos) == 72) ? 1 : -1];
typedef char ffm_plan_offset_target_quat[(offsetof(ffm_plan, target_quat) == 96) ? 1 : -1];
typedef char ffm_plan_offset_tau[(offsetof(ffm_plan, tau) == 128) ? 1 : -1];
typedef char ffm_plan_offset_q[(offsetof(ffm_plan, q) == 19328) ? 1 : -1];
typedef char ffm_plan_offset_qd[(offsetof(ffm_plan, qd) == 38528) ? 1 : -1];
typedef char ffm_plan_size_is_documented[(sizeof(ffm_plan) == 57728) ? 1 : -1];

#if defined(__GNUC__)
#define FFM_PLAN_NOINLINE __attribute__((noinline))
#else
#define FFM_PLAN_NOINLINE
#endif

/* ==== the parser ==== */

#define PLAN_MAX_FIELDS 19   /* a step line: the index, 6 torques, 6 angles, 6 rates */
#define PLAN_NUMBER_MAX 32   /* characters in one number: %.17g writes at most 24 */
#define PLAN_SHOW 40         /* characters of a bad token quoted in a message */
#define PLAN_CRC_LINE 14     /* "crc32 " and 8 hex digits */

typedef struct {
    const char *text;
    size_t body;        /* bytes before the crc32 line: what the line walk covers */
    size_t pos;         /* start of the next line */
    int line;           /* 1-based number of the current line; 0 before the first */
    char *err;
    size_t cap;         /* 0: no message wanted */
    int nf;             /* fields of the current line (all of them, even past PLAN_MAX_FIELDS) */
    size_t fpos[PLAN_MAX_FIELDS];
    size_t flen[PLAN_MAX_FIELDS];
} plan_reader;

/* One line of message: "line L: " (none when L is 0), then the rest, written by FAIL's snprintf at the call site
 * (so that -Wformat checks each format against its arguments; no va_list: clang-tidy 14's analyzer misreads one
 * when it checks several files in one run). msg_at writes the prefix and says where the rest goes; msg_room how
 * much room is left there. Each computes the prefix's length itself, so the order in which a call evaluates
 * them does not matter. */
static size_t msg_prefix_len(const plan_reader *r)
{
    const int n = r->line > 0 ? snprintf(NULL, 0, "line %d: ", r->line) : 0;
    return n > 0 ? (size_t)n : 0u;
}

static char *msg_at(plan_reader *r)
{
    const size_t n = msg_prefix_len(r);
    if (r->cap == 0) return NULL;
    if (r->line > 0) (void)snprintf(r->err, r->cap, "line %d: ", r->line);
    else r->err[0] = '\0';
    return n < r->cap ? r->err + n : NULL;
}

static size_t msg_room(const plan_reader *r)
{
    const size_t n = msg_prefix_len(r);
    return n < r->cap ? r->cap - n : 0u;
}

static int failed(int message_length)
{
    (void)message_length;   /* a message cut short is still a message: the failure is what counts */
    return -1;
}

/* Returns -1, what every failure returns, with the message in r->err. */
#define FAIL(r, ...) failed(snprintf(msg_at(r), msg_room(r), __VA_ARGS__))

static const char *field_text(const plan_reader *r, int f) { return r->text + r->fpos[f]; }
static int field_show(const plan_reader *r, int f) { return r->flen[f] > PLAN_SHOW ? PLAN_SHOW : (int)r->flen[f]; }

static int field_is(const plan_reader *r, int f, const char *s)
{
    const size_t n = strlen(s);
    return r->flen[f] == n && memcmp(field_text(r, f), s, n) == 0;
}

/* The next line of the body into fields. 0 when there is one, 1 at the crc32 line (no more), -1 on a bad one.
 * Fields are separated by exactly one space: a leading, trailing or double space makes an empty field. */
static int next_line(plan_reader *r)
{
    size_t i = r->pos, start = r->pos;
    if (r->pos >= r->body) {
        r->line++;   /* the crc32 line is the one the caller meets */
        return 1;
    }
    r->line++;
    r->nf = 0;
    for (;;) {
        const char c = r->text[i];   /* the body ends in '\n' (the crc32 line follows one): the loop ends */
        if (c == ' ' || c == '\n') {
            if (i == start) {
                if (c == '\n' && r->nf == 0) return FAIL(r, "a blank line (none is allowed)");
                return FAIL(r, "field %d is empty (a leading, trailing or double space)", r->nf + 1);
            }
            if (r->nf < PLAN_MAX_FIELDS) {
                r->fpos[r->nf] = start;
                r->flen[r->nf] = i - start;
            }
            r->nf++;
            start = i + 1;
            if (c == '\n') break;
        }
        i++;
    }
    r->pos = i + 1;
    return 0;
}

static int is_number_char(char c)
{
    return (c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == 'e' || c == 'E';
}

/* Field f as a finite double: strtod over the whole token, from a set of characters that leaves out nan, inf
 * and hex floats (none of which %.17g writes for a finite number). */
static int field_number(plan_reader *r, int f, double *out, const char *name)
{
    const char *s = field_text(r, f);
    const size_t n = r->flen[f];
    double v = 0.0;
    size_t i;
    int ok = n <= PLAN_NUMBER_MAX;
    for (i = 0; ok && i < n; i++) ok = is_number_char(s[i]);
    if (ok) {
        char buf[PLAN_NUMBER_MAX + 1];   /* strtod needs a terminated string; the text is not */
        char *end = NULL;
        memcpy(buf, s, n);
        buf[n] = '\0';
        v = strtod(buf, &end);
        ok = end == buf + n;
    }
    if (!ok) return FAIL(r, "%s: '%.*s' is not a number", name, field_show(r, f), s);
    if (!isfinite(v)) return FAIL(r, "%s: %.*s is not finite", name, field_show(r, f), s);
    *out = v;
    return 0;
}

/* Field f as a whole number in decimal, as %d writes it (no sign, no leading zero), at most 9 digits. */
static int field_count(plan_reader *r, int f, long *out, const char *name)
{
    const char *s = field_text(r, f);
    const size_t n = r->flen[f];
    long v = 0;
    size_t i;
    int ok = n >= 1 && n <= 9 && !(n > 1 && s[0] == '0');
    for (i = 0; ok && i < n; i++) {
        ok = s[i] >= '0' && s[i] <= '9';
        if (ok) v = v * 10 + (long)(s[i] - '0');   /* at most 9 digits: fits a 32-bit long */
    }
    if (!ok) return FAIL(r, "%s: '%.*s' is not a whole number", name, field_show(r, f), s);
    *out = v;
    return 0;
}

/* A header line: its key, then exactly n numbers into v. */
static int header_line(plan_reader *r, const char *key, int n, double *v, const char *const *names)
{
    int rc = next_line(r), i;
    if (rc < 0) return rc;
    if (rc > 0) return FAIL(r, "expected '%s', got the crc32 line (the file ends early)", key);
    if (!field_is(r, 0, key)) return FAIL(r, "expected '%s', got '%.*s'", key, field_show(r, 0), field_text(r, 0));
    if (r->nf != 1 + n) return FAIL(r, "%s: expected %d number%s, got %d", key, n, n == 1 ? "" : "s", r->nf - 1);
    for (i = 0; i < n; i++) {
        char name[48];
        if (names != NULL) (void)snprintf(name, sizeof name, "%s %s", key, names[i]);
        else (void)snprintf(name, sizeof name, "%s", key);
        if (field_number(r, 1 + i, &v[i], name) != 0) return -1;
    }
    return 0;
}

static int parse_header(plan_reader *r, ffm_plan *out)
{
    static const char *const q_names[NJ] = {"q1", "q2", "q3", "q4", "q5", "q6"};
    static const char *const xyz[3] = {"x", "y", "z"};
    static const char *const wxyz[4] = {"w", "x", "y", "z"};
    const double pos_lo = ffm_obs_field_lo(FFM_OBS_FIELD_target_pos), pos_hi = ffm_obs_field_hi(FFM_OBS_FIELD_target_pos);
    const double q_max = ffm_obs_field_hi(FFM_OBS_FIELD_joint_pos);
    double n2 = 0.0, norm;
    long steps = 0;
    int rc = next_line(r), i;
    if (rc < 0) return rc;
    if (rc > 0) return FAIL(r, "expected 'ffm-plan 1', got the crc32 line (the file ends early)");
    if (!field_is(r, 0, "ffm-plan"))
        return FAIL(r, "magic: expected 'ffm-plan', got '%.*s' (not a plan file)", field_show(r, 0), field_text(r, 0));
    if (r->nf != 2) return FAIL(r, "expected 'ffm-plan 1', got %d fields", r->nf);
    if (!field_is(r, 1, "1"))
        return FAIL(r, "version: '%.*s' is not supported (this runtime reads version %d)", field_show(r, 1),
                    field_text(r, 1), FFM_PLAN_FORMAT_VERSION);

    if (header_line(r, "dt_s", 1, &out->dt, NULL) != 0) return -1;
    if (!(fabs(out->dt - FFM_PLAN_DT_S) <= 1e-12))
        return FAIL(r, "dt_s: %.*s is not the control period %g s (within 1e-12)", field_show(r, 1), field_text(r, 1),
                    FFM_PLAN_DT_S);

    rc = next_line(r);
    if (rc < 0) return rc;
    if (rc > 0) return FAIL(r, "expected 'steps', got the crc32 line (the file ends early)");
    if (!field_is(r, 0, "steps")) return FAIL(r, "expected 'steps', got '%.*s'", field_show(r, 0), field_text(r, 0));
    if (r->nf != 2) return FAIL(r, "steps: expected 1 number, got %d", r->nf - 1);
    if (field_count(r, 1, &steps, "steps") != 0) return -1;
    if (steps < 1 || steps > FFM_PLAN_MAX_STEPS) return FAIL(r, "steps: %ld is not in 1..%d", steps, FFM_PLAN_MAX_STEPS);
    out->steps = (int32_t)steps;

    if (header_line(r, "obstacle_radius_m", 1, &out->obstacle_radius, NULL) != 0) return -1;
    if (!(out->obstacle_radius >= 0.0 && out->obstacle_radius <= 10.0))
        return FAIL(r, "obstacle_radius_m: %.*s is not in [0, 10] m", field_show(r, 1), field_text(r, 1));

    if (header_line(r, "start_joint_pos", NJ, out->start_q, q_names) != 0) return -1;
    for (i = 0; i < NJ; i++)
        if (!(fabs(out->start_q[i]) <= q_max))
            return FAIL(r, "start_joint_pos q%d = %.*s is beyond +-%g rad (the core's plausible range)", i + 1,
                        field_show(r, 1 + i), field_text(r, 1 + i), q_max);

    if (header_line(r, "target_pos", 3, out->target_pos, xyz) != 0) return -1;
    for (i = 0; i < 3; i++)
        if (!(out->target_pos[i] >= pos_lo && out->target_pos[i] <= pos_hi))
            return FAIL(r, "target_pos %s = %.*s is outside [%g, %g] m (the core's plausible range)", xyz[i],
                        field_show(r, 1 + i), field_text(r, 1 + i), pos_lo, pos_hi);

    if (header_line(r, "target_quat", 4, out->target_quat, wxyz) != 0) return -1;
    for (i = 0; i < 4; i++) n2 += out->target_quat[i] * out->target_quat[i];
    norm = sqrt(n2);
    if (!(fabs(norm - 1.0) <= 1e-6)) return FAIL(r, "target_quat: its norm %.9g is not 1 within 1e-6", norm);
    for (i = 0; i < 4; i++) out->target_quat[i] /= norm;
    return 0;
}

/* Step line k: "k tau1..6 q1..6 qd1..6", each within its bound. */
static int parse_step(plan_reader *r, ffm_plan *out, int k, const ffm_robot_model *m)
{
    const double q_max = ffm_obs_field_hi(FFM_OBS_FIELD_joint_pos);
    const double qd_max = ffm_obs_field_hi(FFM_OBS_FIELD_joint_vel);
    char want[16];
    int rc = next_line(r), j;
    if (rc < 0) return rc;
    if (rc > 0) return FAIL(r, "steps: the header says %d step lines, the file has %d", out->steps, k);
    (void)snprintf(want, sizeof want, "%d", k);
    if (!field_is(r, 0, want))
        return FAIL(r, "step index: expected %d, got '%.*s' (steps out of order or missing)", k, field_show(r, 0),
                    field_text(r, 0));
    if (r->nf != 1 + 3 * NJ)
        return FAIL(r, "step %d: expected %d fields (the index, 6 torques, 6 angles, 6 rates), got %d", k, 1 + 3 * NJ, r->nf);
    for (j = 0; j < NJ; j++) {
        char name[32];
        (void)snprintf(name, sizeof name, "step %d: tau%d", k, j + 1);
        if (field_number(r, 1 + j, &out->tau[k][j], name) != 0) return -1;
        if (!(fabs(out->tau[k][j]) <= m->effort_limit[j] + 1e-9))
            return FAIL(r, "step %d: tau%d = %.*s exceeds the effort limit %g Nm", k, j + 1, field_show(r, 1 + j),
                        field_text(r, 1 + j), m->effort_limit[j]);
    }
    for (j = 0; j < NJ; j++) {
        char name[32];
        (void)snprintf(name, sizeof name, "step %d: q%d", k, j + 1);
        if (field_number(r, 1 + NJ + j, &out->q[k][j], name) != 0) return -1;
        if (!(fabs(out->q[k][j]) <= q_max))
            return FAIL(r, "step %d: q%d = %.*s is beyond +-%g rad (the core's plausible range)", k, j + 1,
                        field_show(r, 1 + NJ + j), field_text(r, 1 + NJ + j), q_max);
        if (k == 0 && !(fabs(out->q[0][j] - out->start_q[j]) <= 1e-9))
            return FAIL(r, "step 0: q%d = %.*s is not start_joint_pos q%d = %.17g (within 1e-9)", j + 1,
                        field_show(r, 1 + NJ + j), field_text(r, 1 + NJ + j), j + 1, out->start_q[j]);
    }
    for (j = 0; j < NJ; j++) {
        char name[32];
        (void)snprintf(name, sizeof name, "step %d: qd%d", k, j + 1);
        if (field_number(r, 1 + 2 * NJ + j, &out->qd[k][j], name) != 0) return -1;
        if (!(fabs(out->qd[k][j]) <= qd_max))
            return FAIL(r, "step %d: qd%d = %.*s exceeds %g rad/s (the core's plausible joint rate)", k, j + 1,
                        field_show(r, 1 + 2 * NJ + j), field_text(r, 1 + 2 * NJ + j), qd_max);
    }
    return 0;
}

static int hex_digit(char c) { return (c >= '0' && c <= '9') ? c - '0' : ((c >= 'a' && c <= 'f') ? c - 'a' + 10 : -1); }

static int parse_all(plan_reader *r, ffm_plan *out, size_t len)
{
    const ffm_robot_model *m = ffm_robot_model_urdf();
    const char *t = r->text;
    size_t i, last;
    uint32_t crc = 0, want = 0;
    int lines = 0, col = 1, k, rc;
    if (len > FFM_PLAN_MAX_BYTES)
        return FAIL(r, "the file is %lu bytes, more than the %d a plan may have", (unsigned long)len, FFM_PLAN_MAX_BYTES);
    /* integrity first: a truncated or corrupt file is reported as that, not by whatever field it broke */
    r->line = 1;
    if (len == 0) return FAIL(r, "the file is empty");
    for (i = 0; i < len; i++) {
        const unsigned char c = (unsigned char)t[i];
        if (c == '\n') {
            r->line++;
            col = 1;
            continue;
        }
        if (c < 0x20u || c > 0x7eu)
            return FAIL(r, "byte 0x%02x in column %d is not printable ASCII%s", (unsigned)c, col,
                        c == '\r' ? " (a carriage return: CRLF line ends?)" : "");
        col++;
    }
    lines = r->line - (t[len - 1] == '\n' ? 1 : 0);
    r->line = lines;
    if (t[len - 1] != '\n') return FAIL(r, "the file does not end in a newline (truncated?)");
    for (last = len - 1; last > 0 && t[last - 1] != '\n'; last--) {
    }
    if (len - last != PLAN_CRC_LINE + 1 || memcmp(t + last, "crc32 ", 6) != 0)
        return FAIL(r, "expected the last line to be 'crc32' and 8 lowercase hex digits, got '%.*s' (truncated?)",
                    (int)((len - 1 - last) > PLAN_SHOW ? PLAN_SHOW : (len - 1 - last)), t + last);
    for (i = 0; i < 8; i++) {
        const int h = hex_digit(t[last + 6 + i]);
        if (h < 0) return FAIL(r, "crc32: '%.8s' is not 8 lowercase hex digits", t + last + 6);
        want = (want << 4) | (uint32_t)h;
    }
    crc = ffm_crc32_bytes(0, (const unsigned char *)t, last);
    if (crc != want)
        return FAIL(r, "crc32: the file's bytes give %08lx, the line says %08lx (corrupt or truncated)",
                    (unsigned long)crc, (unsigned long)want);
    out->crc = want;
    /* then the content, line by line */
    r->body = last;
    r->pos = 0;
    r->line = 0;
    if (parse_header(r, out) != 0) return -1;
    for (k = 0; k < out->steps; k++)
        if (parse_step(r, out, k, m) != 0) return -1;
    rc = next_line(r);
    if (rc < 0) return rc;
    if (rc == 0) return FAIL(r, "steps: the header says %d step lines, more follow", out->steps);
    return 0;
}

uint32_t ffm_plan_parse(ffm_plan *out, const char *text, size_t len, char *err, size_t err_cap)
{
    plan_reader r;
    memset(&r, 0, sizeof r);
    r.err = err;
    r.cap = err == NULL ? 0 : err_cap;
    if (r.cap > 0) err[0] = '\0';
    if (out == NULL || text == NULL) {
        (void)FAIL(&r, "no plan to parse into, or no text (NULL)");
        return FFM_FAULT_NULL_ARG;
    }
    memset(out, 0, sizeof *out);
    r.text = text;
    if (parse_all(&r, out, len) != 0) {
        memset(out, 0, sizeof *out);   /* never half valid: steps 0 is "not a plan" everywhere */
        return FFM_FAULT_PLAN;
    }
    return 0;
}

size_t ffm_plan_size(void) { return sizeof(ffm_plan); }

static int plan_is_parsed(const ffm_plan *p) { return p != NULL && p->steps >= 1 && p->steps <= FFM_PLAN_MAX_STEPS; }

int ffm_plan_steps(const ffm_plan *p) { return plan_is_parsed(p) ? (int)p->steps : 0; }

uint32_t ffm_plan_step(const ffm_plan *p, int k, double tau[NJ], double q[NJ], double qd[NJ])
{
    if (p == NULL) return FFM_FAULT_NULL_ARG;
    if (!plan_is_parsed(p) || k < 0 || k >= p->steps) return FFM_FAULT_INPUT_RANGE;
    if (tau != NULL) memcpy(tau, p->tau[k], sizeof p->tau[k]);
    if (q != NULL) memcpy(q, p->q[k], sizeof p->q[k]);
    if (qd != NULL) memcpy(qd, p->qd[k], sizeof p->qd[k]);
    return 0;
}

/* ==== the tracker ==== */

/* The same as ffm_baselines.c's: continuous joints, the error is the short way round, in [-pi, pi). */
static double wrap_angle(double a)
{
    const double two_pi = 2.0 * FFM_PI;
    double w = a - two_pi * floor((a + FFM_PI) / two_pi);
    return w >= FFM_PI ? w - two_pi : w;
}

static double clamp(double v, double bound) { return v > bound ? bound : (v < -bound ? -bound : v); }

uint32_t ffm_plan_tracker_init(ffm_plan_tracker *t, const ffm_plan *plan, const ffm_robot_model *m)
{
    uint32_t faults;
    if (t == NULL) return FFM_FAULT_NULL_ARG;
    memset(t, 0, sizeof *t);
    t->check_joint = -1;
    /* Tracking feedback: a critically damped 4 rad/s loop per joint on the acceleration level (through H*): 0.25 s,
     * ten control steps, to correct a model mismatch, and Kd dt = 0.2, far inside the sampled loop's limit of 2. */
    t->g.wn = 4.0;
    t->g.zeta = 1.0;
    /* The joint state is not noisy in this sensor model: the plan starts where it was made, at rest, or not. */
    t->g.start_q_tol = 1e-3;
    t->g.start_qd_tol = 1e-3;
    /* The target is noisy: the paper's sensor multiplies each component of the EE-relative target vector by
     * 1 + U[-0.1, 0.1], so |p_meas - p_true| <= 0.1 |p_true - ee| <= 0.111 |p_meas - ee|; 0.2 is about twice
     * that, and 0.02 m covers what vanishes with the range at the goal. The quaternion's components get the
     * same factors: that turns it by at most 2 asin(0.1) = 11.5 deg; 25 deg is about twice that. A target
     * outside these is another target, or one that moved: the plan was not made for it. */
    t->g.target_pos_tol = 0.02;
    t->g.target_pos_rel = 0.2;
    t->g.target_rot_tol = 25.0 * FFM_PI / 180.0;
    /* 0.1 rad: the feedback can no longer pull the arm back onto a plan made at the torque bounds (it has no
     * torque to spare there); from here hold-avoid, which closes the loop on the target itself, does better */
    t->g.track_q_tol = 0.1;
    if (plan == NULL || m == NULL) return FFM_FAULT_NULL_ARG;
    faults = ffm_baseline_init(&t->hold, FFM_CONTROLLER_HOLD_AVOID, m);
    if (faults != 0) return faults;
    if (!plan_is_parsed(plan) || !(fabs(plan->dt - FFM_PLAN_DT_S) <= 1e-12) ||
        ffm_hold_avoid_set_obstacle_radius(&t->hold, plan->obstacle_radius) != 0)
        return FFM_FAULT_PLAN;
    t->plan = plan;
    t->model = m;
    return 0;
}

void ffm_plan_tracker_reset(ffm_plan_tracker *t)
{
    if (t == NULL) return;
    t->phase = FFM_PLAN_WAIT;
    t->end = FFM_PLAN_END_NONE;
    t->s0 = 0;
    t->step = 0;
    t->end_seq = 0;
    t->check = FFM_PLAN_CHECK_NONE;
    t->check_joint = -1;
    t->check_value = 0.0;
    t->check_limit = 0.0;
    ffm_baseline_new_episode(&t->hold);
}

/* HOLD from now on, and why (a report reads the check). */
static void begin_hold(ffm_plan_tracker *t, int end, int check, int joint, double value, double limit, int64_t seq)
{
    t->phase = FFM_PLAN_HOLD;
    t->end = end;
    t->check = check;
    t->check_joint = joint;
    t->check_value = value;
    t->check_limit = limit;
    t->end_seq = seq;
    t->transitions++;
    if (end == FFM_PLAN_END_COMPLETED) t->completions++;
    else if (end == FFM_PLAN_END_REFUSED) t->refusals++;
    else t->aborts++;
}

/* The measured target against the plan's: FFM_PLAN_CHECK_NONE, or the check it fails with its value and bound. */
static int target_check(const ffm_plan_tracker *t, const ffm_baseline_input *x, double *value, double *limit)
{
    const ffm_plan *p = t->plan;
    double dp[3], rel[3], dot = 0.0;
    int i;
    for (i = 0; i < 3; i++) {
        dp[i] = x->target_pos[i] - p->target_pos[i];
        rel[i] = x->target_pos[i] - x->ee_pos[i];
    }
    *value = ffm_v3_norm(dp);
    *limit = t->g.target_pos_tol + t->g.target_pos_rel * ffm_v3_norm(rel);
    if (!(*value <= *limit)) return FFM_PLAN_CHECK_TARGET_POS;
    for (i = 0; i < 4; i++) dot += x->target_quat[i] * p->target_quat[i];   /* both unit: checked, normalized */
    *value = 2.0 * acos(fmin(1.0, fabs(dot)));   /* q and -q are one rotation */
    *limit = t->g.target_rot_tol;
    if (!(*value <= *limit)) return FFM_PLAN_CHECK_TARGET_ROT;
    return FFM_PLAN_CHECK_NONE;
}

/* WAIT -> TRACK when the state is the plan's start and the target the plan's; else HOLD for the stream. */
static void start_check(ffm_plan_tracker *t, const ffm_baseline_input *x, int64_t seq)
{
    const ffm_plan *p = t->plan;
    double worst = -1.0, value = 0.0, limit = 0.0;
    int j, wj = -1, check;
    for (j = 0; j < NJ; j++) {
        const double e = fabs(wrap_angle(x->joint_pos[j] - p->start_q[j]));
        if (e > worst) { worst = e; wj = j; }
    }
    if (!(worst <= t->g.start_q_tol)) {
        begin_hold(t, FFM_PLAN_END_REFUSED, FFM_PLAN_CHECK_JOINT_POS, wj, worst, t->g.start_q_tol, seq);
        return;
    }
    worst = -1.0;
    for (j = 0; j < NJ; j++)
        if (fabs(x->joint_vel[j]) > worst) { worst = fabs(x->joint_vel[j]); wj = j; }
    if (!(worst <= t->g.start_qd_tol)) {
        begin_hold(t, FFM_PLAN_END_REFUSED, FFM_PLAN_CHECK_JOINT_VEL, wj, worst, t->g.start_qd_tol, seq);
        return;
    }
    check = target_check(t, x, &value, &limit);
    if (check != FFM_PLAN_CHECK_NONE) {
        begin_hold(t, FFM_PLAN_END_REFUSED, check, -1, value, limit, seq);
        return;
    }
    t->phase = FFM_PLAN_TRACK;
    t->s0 = seq;
    t->step = 0;
    t->starts++;
    t->transitions++;
}

/* One TRACK act: the step of this seq, or HOLD (completed or aborted; the caller then flies hold-avoid).
 * Not inlined: its 2.5 kB of kinematics would otherwise sit in the caller's frame under hold-avoid's 11 kB. */
static FFM_PLAN_NOINLINE uint32_t track(double torque[NJ], ffm_plan_tracker *t, const ffm_baseline_input *x, int64_t seq)
{
    const ffm_plan *p = t->plan;
    const ffm_robot_model *m = t->model;
    const double kp = t->g.wn * t->g.wn, kd = 2.0 * t->g.zeta * t->g.wn;
    double worst = -1.0, value = 0.0, limit = 0.0, a[NJ];
    ffm_fk fk;
    ffm_free_floating_dyn d;
    uint64_t k;
    int i, j, wj = -1, check;
    if (seq < t->s0) {   /* the supervisor never passes an older state in a stream: treat it as corrupt */
        begin_hold(t, FFM_PLAN_END_ABORTED_SEQ, FFM_PLAN_CHECK_SEQ, -1, (double)seq, (double)t->s0, seq);
        return 0;
    }
    k = (uint64_t)seq - (uint64_t)t->s0;   /* exact: 0 <= seq - s0 < 2^64, without a signed overflow */
    if (k >= (uint64_t)p->steps) {
        t->step = p->steps;
        begin_hold(t, FFM_PLAN_END_COMPLETED, FFM_PLAN_CHECK_NONE, -1, 0.0, 0.0, seq);
        return 0;
    }
    t->step = (int64_t)k;
    for (j = 0; j < NJ; j++) {
        const double e = fabs(wrap_angle(x->joint_pos[j] - p->q[k][j]));
        if (e > worst) { worst = e; wj = j; }
    }
    if (!(worst <= t->g.track_q_tol)) {
        begin_hold(t, FFM_PLAN_END_ABORTED_TRACKING, FFM_PLAN_CHECK_TRACKING, wj, worst, t->g.track_q_tol, seq);
        return 0;
    }
    check = target_check(t, x, &value, &limit);
    if (check != FFM_PLAN_CHECK_NONE) {
        begin_hold(t, FFM_PLAN_END_ABORTED_TARGET, check, -1, value, limit, seq);
        return 0;
    }
    /* feed-forward plus the feedback's acceleration through the free-floating inertia at the measured state */
    ffm_forward_kinematics(&fk, m, x->base_pos, x->base_quat, x->joint_pos);
    if (ffm_free_floating(&d, m, &fk) != 0) return FFM_FAULT_BASELINE_NUMERIC;
    for (j = 0; j < NJ; j++)
        a[j] = kp * wrap_angle(p->q[k][j] - x->joint_pos[j]) + kd * (p->qd[k][j] - x->joint_vel[j]);
    for (i = 0; i < NJ; i++) {
        double u = p->tau[k][i];
        for (j = 0; j < NJ; j++) u += d.h_free.m[i][j] * a[j];
        torque[i] = clamp(u, m->effort_limit[i]);
    }
    t->steps_flown++;
    return 0;
}

uint32_t ffm_plan_tracker_act(double torque[NJ], ffm_plan_tracker *t, const ffm_baseline_input *in, int64_t seq)
{
    ffm_baseline_input x;
    uint32_t faults;
    int j;
    if (torque == NULL) return FFM_FAULT_NULL_ARG;
    for (j = 0; j < NJ; j++) torque[j] = 0.0;
    if (t == NULL || in == NULL) return FFM_FAULT_NULL_ARG;
    if (t->plan == NULL || t->model == NULL) return FFM_FAULT_PLAN;
    faults = ffm_baseline_check_input(&x, in);
    if (faults != 0) return faults;
    if (t->phase == FFM_PLAN_WAIT) start_check(t, &x, seq);
    if (t->phase == FFM_PLAN_TRACK) {
        faults = track(torque, t, &x, seq);
        if (t->phase == FFM_PLAN_TRACK) {
            /* the output check, as every controller's: finite and within the bounds, or nothing leaves */
            for (j = 0; j < NJ && faults == 0; j++) {
                if (!isfinite(torque[j])) faults |= FFM_FAULT_OUTPUT_NONFINITE;
                else if (fabs(torque[j]) > t->model->effort_limit[j]) faults |= FFM_FAULT_OUTPUT_RANGE;
            }
            if (faults != 0)
                for (j = 0; j < NJ; j++) torque[j] = 0.0;
            return faults;
        }
    }
    if (t->phase == FFM_PLAN_HOLD) return ffm_baseline_act(torque, &t->hold, in);
    return FFM_FAULT_PLAN;   /* a phase no code sets: the tracker's memory is not what it wrote */
}

/* ---- identity ---- */

/* every gain is in the identity (8 below): a field added to the struct and not there stops the build */
typedef char ffm_plan_identity_covers_gains[(sizeof(ffm_plan_gains) == 8 * sizeof(double)) ? 1 : -1];

static uint32_t crc_u64(uint32_t crc, uint64_t u)
{
    unsigned char b[8];
    int i;
    for (i = 0; i < 8; i++) b[i] = (unsigned char)((u >> (8 * i)) & 0xFFu);   /* little-endian on any host */
    return ffm_crc32_bytes(crc, b, sizeof b);
}

static uint32_t crc_double(uint32_t crc, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    return crc_u64(crc, u);
}

uint32_t ffm_plan_tracker_identity(const ffm_plan_tracker *t)
{
    static const unsigned char name[] = "plan";
    const ffm_plan_gains *g;
    uint32_t crc;
    if (t == NULL || t->plan == NULL || t->model == NULL) return 0;
    g = &t->g;
    crc = ffm_crc32_bytes(0, name, sizeof name - 1);
    crc = crc_double(crc, g->wn);
    crc = crc_double(crc, g->zeta);
    crc = crc_double(crc, g->start_q_tol);
    crc = crc_double(crc, g->start_qd_tol);
    crc = crc_double(crc, g->target_pos_tol);
    crc = crc_double(crc, g->target_pos_rel);
    crc = crc_double(crc, g->target_rot_tol);
    crc = crc_double(crc, g->track_q_tol);
    crc = crc_u64(crc, (uint64_t)t->plan->crc);
    crc = crc_u64(crc, (uint64_t)ffm_baseline_identity(&t->hold));   /* its gains, the plan's radius, the URDF */
    return crc_u64(crc, (uint64_t)t->model->urdf_crc32);
}

size_t ffm_plan_tracker_size(void) { return sizeof(ffm_plan_tracker); }
