#include "ffm_obs.h"

#include <math.h>

#if !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

typedef struct {
    const char *name;
    int n;            /* components */
    int obs_off;      /* index into the observation */
    int state_off;    /* byte offset in ffm_state, -1 when derived */
    int kind;         /* FFM_KIND_* */
    double lo;        /* plausible range of each component */
    double hi;
} ffm_field;

static const ffm_field fields[FFM_OBS_NFIELDS] = {
#define FFM_X(name, n, lo, hi, q) {#name, n, FFM_OBS_OFF_##name, (int)offsetof(ffm_state, name), q, lo, hi},
    FFM_STATE_FIELDS(FFM_X)
#undef FFM_X
#define FFM_X(name, lo, hi) {#name, 1, FFM_OBS_OFF_##name, -1, 0, lo, hi},
    FFM_DERIVED_FIELDS(FFM_X)
#undef FFM_X
};

/* C99 has no _Static_assert: a negative array size stops the build when the table and FFM_OBS_DIM_PP differ. */
typedef char ffm_obs_dim_matches_table[(FFM_OBS_DIM == FFM_OBS_DIM_PP) ? 1 : -1];

/* Where state field f starts in the caller's struct (NULL for a derived field): one case per table row,
 * so the builder reads each field by name, with no pointer casts or byte offsets. */
static const double *state_field(const ffm_state *state, int f)
{
    const double *p;
    switch (f) {
#define FFM_X(name, n, lo, hi, q) \
    case FFM_OBS_FIELD_##name: \
        p = state->name; \
        break;
    FFM_STATE_FIELDS(FFM_X)
#undef FFM_X
    default:
        p = NULL;
        break;
    }
    return p;
}

/* Guard one component: non-finite -> 0, out of range -> clamped. Keeps the output finite and bounded
 * however corrupt the input, so a float cast of 1e300 can never become Inf. */
static double guard(double v, double lo, double hi, uint32_t *faults)
{
    double g = v;
    if (isfinite(v) == 0) {
        *faults |= FFM_FAULT_INPUT_NONFINITE;
        g = 0.0;
    } else if (v < lo) {
        *faults |= FFM_FAULT_INPUT_RANGE;
        g = lo;
    } else if (v > hi) {
        *faults |= FFM_FAULT_INPUT_RANGE;
        g = hi;
    } else {
        /* in range: passed through */
    }
    return g;
}

/* The joints are continuous: the observation sees the angle modulo one turn, in [-pi, pi). */
static double wrap_angle(double a)
{
    const double two_pi = 2.0 * FFM_PI;
    double w = a - (two_pi * floor((a + FFM_PI) / two_pi));
    if (w >= FFM_PI) {
        w -= two_pi; /* rounding at the upper edge */
    }
    return w;
}

/* Normalize and sign-fix q in place: q and -q are the same rotation, and the network must see one of them. */
static void quat_canonical(double q[4], uint32_t *faults)
{
    double norm = sqrt((((q[0] * q[0]) + (q[1] * q[1])) + (q[2] * q[2])) + (q[3] * q[3]));
    int zero = 0;
    if (!(fabs(norm - 1.0) <= FFM_OBS_QUAT_NORM_TOL)) {
        *faults |= FFM_FAULT_INPUT_QUAT;
        if (!(norm > 1e-9)) {
            q[0] = 1.0; q[1] = 0.0; q[2] = 0.0; q[3] = 0.0;
            zero = 1;
        }
    }
    if (zero == 0) {
        int first = 4;
        int i;
        for (i = 0; i < 4; i++) {
            q[i] /= norm;
        }
        for (i = 3; i >= 0; i--) { /* the first non-zero component */
            if (q[i] != 0.0) {
                first = i;
            }
        }
        if ((first < 4) && (q[first] < 0.0)) {
            for (i = 0; i < 4; i++) {
                q[i] = -q[i];
            }
        }
        for (i = 0; i < 4; i++) {
            q[i] += 0.0; /* -0.0 -> +0.0: same bytes for the same rotation */
        }
    }
}

uint32_t ffm_obs_build(float *obs, const ffm_state *state)
{
    double v[FFM_OBS_DIM]; /* guarded values in double: d and theta come from exactly what the network sees */
    const double *ee_q = &v[FFM_OBS_OFF_ee_quat];
    const double *tg_q = &v[FFM_OBS_OFF_target_quat];
    const double *ee_p = &v[FFM_OBS_OFF_ee_pos];
    const double *tg_p = &v[FFM_OBS_OFF_target_pos];
    double dp[3];
    double dot;
    uint32_t faults = 0u;
    int f;
    int k;

    if (obs == NULL) {
        faults = FFM_FAULT_NULL_ARG;
    } else if (state == NULL) {
        for (k = 0; k < FFM_OBS_DIM; k++) {
            obs[k] = 0.0f;
        }
        faults = FFM_FAULT_NULL_ARG;
    } else {
        for (f = 0; f < FFM_OBS_NFIELDS; f++) {
            const ffm_field *fl = &fields[f];
            const double *src = state_field(state, f);
            if (src != NULL) {
                for (k = 0; k < fl->n; k++) {
                    v[fl->obs_off + k] = guard(src[k], fl->lo, fl->hi, &faults);
                }
                if (fl->kind == FFM_KIND_QUAT) {
                    quat_canonical(&v[fl->obs_off], &faults);
                }
                if (fl->kind == FFM_KIND_ANGLE) {
                    for (k = 0; k < fl->n; k++) {
                        v[fl->obs_off + k] = wrap_angle(v[fl->obs_off + k]);
                    }
                }
            }
        }
        for (k = 0; k < 3; k++) {
            dp[k] = tg_p[k] - ee_p[k];
        }
        v[FFM_OBS_OFF_d] = sqrt(((dp[0] * dp[0]) + (dp[1] * dp[1])) + (dp[2] * dp[2]));
        dot = fabs((((ee_q[0] * tg_q[0]) + (ee_q[1] * tg_q[1])) + (ee_q[2] * tg_q[2])) + (ee_q[3] * tg_q[3]));
        if (dot > 1.0) {
            dot = 1.0; /* two unit quaternions can round to a dot an ulp above 1 */
        }
        v[FFM_OBS_OFF_theta] = 2.0 * acos(dot);
        for (k = 0; k < FFM_OBS_DIM; k++) {
            obs[k] = (float)v[k];
        }
    }
    return faults;
}

uint32_t ffm_obs_check(const float *obs)
{
    uint32_t faults = 0u;
    if (obs == NULL) {
        faults = FFM_FAULT_NULL_ARG;
    } else {
        int f;
        for (f = 0; f < FFM_OBS_NFIELDS; f++) {
            const ffm_field *fl = &fields[f];
            double n2 = 0.0;
            int k;
            for (k = 0; k < fl->n; k++) {
                double v = obs[fl->obs_off + k];
                double lo = (fl->kind == FFM_KIND_ANGLE) ? -FFM_PI : fl->lo;
                double hi = (fl->kind == FFM_KIND_ANGLE) ? FFM_PI : fl->hi;
                if (isfinite(v) == 0) {
                    faults |= FFM_FAULT_INPUT_NONFINITE;
                } else if ((v < lo) || (v > hi)) {
                    faults |= FFM_FAULT_INPUT_RANGE;
                } else {
                    /* in range */
                }
                n2 += v * v;
            }
            if ((fl->kind == FFM_KIND_QUAT) && (!(fabs(sqrt(n2) - 1.0) <= FFM_OBS_QUAT_NORM_TOL))) {
                faults |= FFM_FAULT_INPUT_QUAT;
            }
        }
    }
    return faults;
}

uint32_t ffm_obs_build_batch(float *obs, const ffm_state *states, size_t n, uint32_t *faults)
{
    uint32_t all = 0u;
    if ((obs == NULL) || (states == NULL)) {
        all = FFM_FAULT_NULL_ARG;
    } else {
        size_t i;
        for (i = 0; i < n; i++) {
            uint32_t f = ffm_obs_build(&obs[i * (size_t)FFM_OBS_DIM], &states[i]);
            if (faults != NULL) {
                faults[i] = f;
            }
            all |= f;
        }
    }
    return all;
}

int ffm_obs_dim(void) { return FFM_OBS_DIM; }
int ffm_obs_layout_version(void) { return FFM_OBS_LAYOUT_VERSION; }
int ffm_obs_field_count(void) { return FFM_OBS_NFIELDS; }
size_t ffm_state_size(void) { return sizeof(ffm_state); }

static int valid(int i) { return ((i >= 0) && (i < (int)FFM_OBS_NFIELDS)) ? 1 : 0; }
const char *ffm_obs_field_name(int i) { return (valid(i) != 0) ? fields[i].name : NULL; }
int ffm_obs_field_offset(int i) { return (valid(i) != 0) ? fields[i].obs_off : -1; }
int ffm_obs_field_size(int i) { return (valid(i) != 0) ? fields[i].n : -1; }
int ffm_obs_field_state_offset(int i) { return (valid(i) != 0) ? fields[i].state_off : -1; }
int ffm_obs_field_kind(int i) { return (valid(i) != 0) ? fields[i].kind : -1; }
int ffm_obs_field_is_quat(int i) { return ((valid(i) != 0) && (fields[i].kind == FFM_KIND_QUAT)) ? 1 : 0; }
double ffm_obs_field_lo(int i) { return (valid(i) != 0) ? fields[i].lo : 0.0; }
double ffm_obs_field_hi(int i) { return (valid(i) != 0) ? fields[i].hi : 0.0; }

/* Canonical layout string: "ffm-obs/v2;joint_pos[6]wrapped;joint_vel[6];...;theta[1];quat=wxyz,first-nonzero-positive".
 * Written through a sink so the hash needs no buffer (no heap, bounded stack). */
typedef struct {
    char *out;
    size_t cap;
    size_t len;
    uint32_t hash;
} sink;

static void put(sink *s, const char *str)
{
    size_t i;
    for (i = 0; str[i] != '\0'; i++) {
        if ((s->out != NULL) && ((s->len + 1u) < s->cap)) {
            s->out[s->len] = str[i];
        }
        s->len++;
        s->hash = (s->hash ^ (uint32_t)(unsigned char)str[i]) * 16777619u; /* FNV-1a 32 */
    }
}

static void put_int(sink *s, int v_in)
{
    char digits[12];
    int v = v_in;
    int i = (int)sizeof(digits) - 1;
    digits[i] = '\0';
    do {
        i--;
        digits[i] = (char)((int)'0' + (v % 10));
        v /= 10;
    } while ((v > 0) && (i > 0));
    put(s, &digits[i]);
}

static void layout_string(sink *s)
{
    int f;
    put(s, "ffm-obs/v");
    put_int(s, FFM_OBS_LAYOUT_VERSION);
    put(s, ";");
    for (f = 0; f < FFM_OBS_NFIELDS; f++) {
        put(s, fields[f].name);
        put(s, "[");
        put_int(s, fields[f].n);
        put(s, (fields[f].kind == FFM_KIND_ANGLE) ? "]wrapped;" : "];");
    }
    put(s, "quat=wxyz,first-nonzero-positive");
    if ((s->out != NULL) && (s->cap > 0u)) {
        s->out[(s->len < s->cap) ? s->len : (s->cap - 1u)] = '\0';
    }
}

size_t ffm_obs_layout_string(char *out, size_t cap)
{
    sink s;
    s.out = out;
    s.cap = cap;
    s.len = 0;
    s.hash = 2166136261u;
    layout_string(&s);
    return s.len;
}

uint32_t ffm_obs_layout_hash(void)
{
    sink s;
    s.out = NULL;
    s.cap = 0;
    s.len = 0;
    s.hash = 2166136261u;
    layout_string(&s);
    return s.hash;
}
