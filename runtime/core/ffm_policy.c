#include "ffm_policy.h"

#include <math.h>
#include <stddef.h>
#include "ffm_crc32.h"

#if !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

static void safe_action(float *torque)
{
    int i;
    for (i = 0; i < FFM_ACT_DIM; i++) {
        torque[i] = 0.0f;
    }
}

/* The int8 weights' bytes: int8_t is two's complement, 8 bits, so its bytes are the same on every target. */
static uint32_t crc32_int8(uint32_t crc, const int8_t *x, size_t n)
{
    return ffm_crc32_bytes(crc, (const unsigned char *)x, n);
}

uint32_t ffm_policy_crc32(const ffm_policy *p)
{
    uint32_t c = 0u;
    if ((p != NULL) && (p->weights == FFM_WEIGHTS_INT8)) {
        const ffm_mlp *m = &p->mlp;
        const ffm_mlp_q8 *q = &p->q8;
        /* The int8 header's order (docs/checkpoint_format.md); the exporter computes the same with zlib.crc32. */
        c = ffm_crc32_floats(c, m->w1, (size_t)m->n_in * (size_t)m->n_h1);
        c = ffm_crc32_floats(c, m->b1, (size_t)m->n_h1);
        c = crc32_int8(c, q->w2q, (size_t)m->n_h1 * (size_t)m->n_h2);
        c = ffm_crc32_floats(c, q->w2_scale, (size_t)m->n_h2);
        c = ffm_crc32_floats(c, m->b2, (size_t)m->n_h2);
        c = ffm_crc32_floats(c, m->w3, (size_t)m->n_h2 * (size_t)m->n_out);
        c = ffm_crc32_floats(c, m->b3, (size_t)m->n_out);
        c = ffm_crc32_floats(c, m->obs_mean, (size_t)m->n_in);
        c = ffm_crc32_floats(c, m->obs_std, (size_t)m->n_in);
        c = ffm_crc32_floats(c, m->action_scale, (size_t)m->n_out);
    } else if (p != NULL) {
        const ffm_mlp *m = &p->mlp;
        /* Order and extent are part of the header format; the exporter computes the same with zlib.crc32. */
        c = ffm_crc32_floats(c, m->w1, (size_t)m->n_in * (size_t)m->n_h1);
        c = ffm_crc32_floats(c, m->b1, (size_t)m->n_h1);
        c = ffm_crc32_floats(c, m->w2, (size_t)m->n_h1 * (size_t)m->n_h2);
        c = ffm_crc32_floats(c, m->b2, (size_t)m->n_h2);
        c = ffm_crc32_floats(c, m->w3, (size_t)m->n_h2 * (size_t)m->n_out);
        c = ffm_crc32_floats(c, m->b3, (size_t)m->n_out);
        c = ffm_crc32_floats(c, m->obs_mean, (size_t)m->n_in);
        c = ffm_crc32_floats(c, m->obs_std, (size_t)m->n_in);
        c = ffm_crc32_floats(c, m->action_scale, (size_t)m->n_out);
    } else {
        /* no policy: 0 */
    }
    if ((p != NULL) && (p->action != FFM_ACTION_TORQUE)) {
        /* the kind, after the arrays, as 4 little-endian bytes (a torque policy's CRC is the arrays' alone) */
        const uint32_t a = (uint32_t)p->action;
        const unsigned char le[4] = {(unsigned char)(a & 0xffu), (unsigned char)((a >> 8) & 0xffu),
                                     (unsigned char)((a >> 16) & 0xffu), (unsigned char)((a >> 24) & 0xffu)};
        c = ffm_crc32_bytes(c, le, sizeof le);
    }
    return c;
}

/* 1 when every x[i] is finite and, with positive != 0, > 0. */
static int all_finite(const float *x, int n, int positive)
{
    int ok = 1;
    int i;
    for (i = 0; i < n; i++) {
        if ((isfinite(x[i]) == 0) || ((positive != 0) && (!(x[i] > 0.0f)))) {
            ok = 0;
        }
    }
    return ok;
}

/* The int8 policy's own checks: its pointers (mlp.w2 is not used), its format version, finite and positive
 * scales, finite biases around the int8 layer (its arithmetic is then finite for a finite input).
 * Dims are checked by the caller first. */
static uint32_t check_int8(const ffm_policy *p)
{
    const ffm_mlp *m = &p->mlp;
    const ffm_mlp_q8 *q = &p->q8;
    uint32_t faults = 0u;
    if ((q->w2q == NULL) || (q->w2_scale == NULL)) {
        faults = FFM_FAULT_NULL_ARG;
    } else {
        if (q->version != FFM_MLP_Q8_VERSION) {
            faults |= FFM_FAULT_POLICY_LAYOUT;
        }
        if ((all_finite(q->w2_scale, m->n_h2, 1) == 0) || (all_finite(m->b2, m->n_h2, 0) == 0)) {
            faults |= FFM_FAULT_POLICY_SHAPE;
        }
    }
    return faults;
}

/* 1 when p, or any pointer its weight format reads, is NULL. Dims are not yet known to be right, so the
 * int8 pointers are checked here and their contents later. */
static int any_pointer_missing(const ffm_policy *p)
{
    int missing = 0;
    if (p == NULL) {
        missing = 1;
    } else {
        const ffm_mlp *m = &p->mlp;
        if ((m->obs_mean == NULL) || (m->obs_std == NULL) || (m->w1 == NULL) || (m->b1 == NULL) ||
            (m->b2 == NULL) || (m->w3 == NULL) || (m->b3 == NULL) || (m->action_scale == NULL)) {
            missing = 1;
        }
        if ((p->weights == FFM_WEIGHTS_FP32) && (m->w2 == NULL)) {
            missing = 1;
        }
        if ((p->weights == FFM_WEIGHTS_INT8) && ((p->q8.w2q == NULL) || (p->q8.w2_scale == NULL))) {
            missing = 1;
        }
    }
    return missing;
}

uint32_t ffm_policy_check(const ffm_policy *p)
{
    uint32_t faults = 0u;
    if ((p != NULL) && (p->weights != FFM_WEIGHTS_FP32) && (p->weights != FFM_WEIGHTS_INT8)) {
        faults = FFM_FAULT_POLICY_LAYOUT; /* a header format this core does not know: nothing else is read */
    } else if (any_pointer_missing(p) != 0) {
        faults = FFM_FAULT_NULL_ARG;      /* nothing below may read through a NULL pointer */
    } else if ((p->mlp.n_in != FFM_OBS_DIM) || (p->mlp.n_h1 != FFM_HIDDEN1) || (p->mlp.n_h2 != FFM_HIDDEN2) ||
               (p->mlp.n_out != FFM_ACT_DIM) ||
               ((p->action != FFM_ACTION_TORQUE) && (p->action != FFM_ACTION_JOINT_RATE) &&
                (p->action != FFM_ACTION_JOINT_RATE_RESIDUAL))) {
        faults = FFM_FAULT_POLICY_SHAPE; /* nothing below may index by these dims; or a command this core does not know */
    } else {
        const ffm_mlp *m = &p->mlp;
        int i;
        if (p->weights == FFM_WEIGHTS_INT8) {
            faults |= check_int8(p);
        }
        if ((p->layout_version != FFM_OBS_LAYOUT_VERSION) || (p->layout_hash != ffm_obs_layout_hash())) {
            faults |= FFM_FAULT_POLICY_LAYOUT;
        }
        if (ffm_policy_crc32(p) != p->crc32) {
            faults |= FFM_FAULT_POLICY_CRC;
        }
        /* A std of 0 or a non-positive scale would turn a valid input into Inf or a sign flip. */
        for (i = 0; i < m->n_in; i++) {
            if ((!(m->obs_std[i] > 0.0f)) || (isfinite(m->obs_std[i]) == 0) || (isfinite(m->obs_mean[i]) == 0)) {
                faults |= FFM_FAULT_POLICY_SHAPE;
            }
        }
        for (i = 0; i < m->n_out; i++) {
            if ((!(m->action_scale[i] > 0.0f)) || (isfinite(m->action_scale[i]) == 0)) {
                faults |= FFM_FAULT_POLICY_SHAPE;
            }
        }
    }
    return faults;
}

uint32_t ffm_runtime_init(ffm_runtime *rt, const ffm_policy *p)
{
    uint32_t faults = FFM_FAULT_NULL_ARG;
    if (rt != NULL) {
        int i;
        rt->policy = p;
        for (i = 0; i < FFM_MLP_MAX_OUT; i++) {
            rt->action[i] = 0.0f;
        }
        rt->policy_faults = ffm_policy_check(p);
        faults = rt->policy_faults;
    }
    return faults;
}

/* Output check: tanh keeps |a| <= 1 unless the weights are corrupt (NaN propagates through ffm_tanhf). */
static uint32_t act_from_obs(float *torque, ffm_runtime *rt, const float *obs)
{
    const ffm_mlp *m = &rt->policy->mlp;
    float a[FFM_ACT_DIM];
    uint32_t faults;
    if (rt->policy->weights == FFM_WEIGHTS_INT8) {
        faults = ffm_mlp_q8_forward(a, m, &rt->policy->q8, obs, &rt->ws);
    } else {
        faults = ffm_mlp_forward(a, m, obs, &rt->ws);
    }
    if (faults == 0u) {
        int i;
        for (i = 0; i < FFM_ACT_DIM; i++) {
            float t = a[i] * m->action_scale[i];
            if ((isfinite(a[i]) == 0) || (isfinite(t) == 0)) {
                faults |= FFM_FAULT_OUTPUT_NONFINITE;
            } else if ((a[i] < -1.0f) || (a[i] > 1.0f) || (fabsf(t) > m->action_scale[i])) {
                faults |= FFM_FAULT_OUTPUT_RANGE;
            } else {
                /* in range */
            }
            rt->action[i] = a[i];
            torque[i] = t;
        }
    }
    return faults;
}

static uint32_t ready(const float *torque, const ffm_runtime *rt)
{
    uint32_t faults;
    if ((torque == NULL) || (rt == NULL)) {
        faults = FFM_FAULT_NULL_ARG;
    } else if (rt->policy == NULL) {
        faults = FFM_FAULT_POLICY_UNCHECKED;
    } else {
        faults = rt->policy_faults;
    }
    return faults;
}

/* The last step of ffm_act and ffm_act_obs: with no fault from the checks so far (check_faults), the
 * policy's answer to obs; on any fault the safe action, unless torque is NULL (nothing is written then).
 * obs is read only when check_faults is 0. */
static uint32_t act_or_safe(float *torque, ffm_runtime *rt, const float *obs, uint32_t check_faults)
{
    uint32_t faults = check_faults;
    if (torque == NULL) {
        faults |= FFM_FAULT_NULL_ARG;
    } else {
        if (faults == 0u) {
            faults = act_from_obs(torque, rt, obs);
        }
        if (faults != 0u) {
            safe_action(torque);
        }
    }
    return faults;
}

uint32_t ffm_act(float *torque, ffm_runtime *rt, const ffm_state *state)
{
    float obs[FFM_OBS_DIM];
    uint32_t faults = ready(torque, rt);   /* NULL torque: FFM_FAULT_NULL_ARG, so no observation is built */
    if (faults == 0u) {
        faults = ffm_obs_build(obs, state);
    }
    return act_or_safe(torque, rt, obs, faults);
}

uint32_t ffm_act_obs(float *torque, ffm_runtime *rt, const float *obs)
{
    uint32_t faults = ready(torque, rt);
    if (faults == 0u) {
        faults = ffm_obs_check(obs);
    }
    return act_or_safe(torque, rt, obs, faults);
}
