#include "ffm_policy.h"

#include <math.h>
#include <stddef.h>
#include "ffm_crc32.h"

static void safe_action(float *torque)
{
    int i;
    for (i = 0; i < FFM_ACT_DIM; i++) torque[i] = 0.0f;
}

uint32_t ffm_policy_crc32(const ffm_policy *p)
{
    const ffm_mlp *m;
    uint32_t c = 0;
    if (p == NULL) return 0;
    m = &p->mlp;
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
    return c;
}

uint32_t ffm_policy_check(const ffm_policy *p)
{
    const ffm_mlp *m;
    uint32_t faults = 0;
    int i;
    if (p == NULL) return FFM_FAULT_NULL_ARG;
    m = &p->mlp;
    if (m->obs_mean == NULL || m->obs_std == NULL || m->w1 == NULL || m->b1 == NULL || m->w2 == NULL ||
        m->b2 == NULL || m->w3 == NULL || m->b3 == NULL || m->action_scale == NULL)
        return FFM_FAULT_NULL_ARG;
    if (m->n_in != FFM_OBS_DIM || m->n_h1 != FFM_HIDDEN1 || m->n_h2 != FFM_HIDDEN2 || m->n_out != FFM_ACT_DIM)
        return FFM_FAULT_POLICY_SHAPE; /* nothing below may index by these dims */
    if (p->layout_version != FFM_OBS_LAYOUT_VERSION || p->layout_hash != ffm_obs_layout_hash())
        faults |= FFM_FAULT_POLICY_LAYOUT;
    if (ffm_policy_crc32(p) != p->crc32) faults |= FFM_FAULT_POLICY_CRC;
    /* A std of 0 or a non-positive scale would turn a valid input into Inf or a sign flip. */
    for (i = 0; i < m->n_in; i++)
        if (!(m->obs_std[i] > 0.0f) || !isfinite(m->obs_std[i]) || !isfinite(m->obs_mean[i]))
            faults |= FFM_FAULT_POLICY_SHAPE;
    for (i = 0; i < m->n_out; i++)
        if (!(m->action_scale[i] > 0.0f) || !isfinite(m->action_scale[i])) faults |= FFM_FAULT_POLICY_SHAPE;
    return faults;
}

uint32_t ffm_runtime_init(ffm_runtime *rt, const ffm_policy *p)
{
    int i;
    if (rt == NULL) return FFM_FAULT_NULL_ARG;
    rt->policy = p;
    for (i = 0; i < FFM_MLP_MAX_OUT; i++) rt->action[i] = 0.0f;
    rt->policy_faults = ffm_policy_check(p);
    return rt->policy_faults;
}

/* Output check: tanh keeps |a| <= 1 unless the weights are corrupt (NaN propagates through tanhf). */
static uint32_t act_from_obs(float *torque, ffm_runtime *rt, const float *obs)
{
    const ffm_mlp *m = &rt->policy->mlp;
    float a[FFM_ACT_DIM];
    uint32_t faults;
    int i;
    faults = ffm_mlp_forward(a, m, obs, &rt->ws);
    if (faults != 0) return faults;
    for (i = 0; i < FFM_ACT_DIM; i++) {
        float t = a[i] * m->action_scale[i];
        if (!isfinite(a[i]) || !isfinite(t)) faults |= FFM_FAULT_OUTPUT_NONFINITE;
        else if (a[i] < -1.0f || a[i] > 1.0f || fabsf(t) > m->action_scale[i]) faults |= FFM_FAULT_OUTPUT_RANGE;
        rt->action[i] = a[i];
        torque[i] = t;
    }
    return faults;
}

static uint32_t ready(const float *torque, const ffm_runtime *rt)
{
    if (torque == NULL || rt == NULL) return FFM_FAULT_NULL_ARG;
    if (rt->policy == NULL) return FFM_FAULT_POLICY_UNCHECKED;
    return rt->policy_faults;
}

uint32_t ffm_act(float *torque, ffm_runtime *rt, const ffm_state *state)
{
    float obs[FFM_OBS_DIM];
    uint32_t faults = ready(torque, rt);
    if (torque == NULL) return faults | FFM_FAULT_NULL_ARG;
    if (faults == 0) faults = ffm_obs_build(obs, state);
    if (faults == 0) faults = act_from_obs(torque, rt, obs);
    if (faults != 0) safe_action(torque);
    return faults;
}

uint32_t ffm_act_obs(float *torque, ffm_runtime *rt, const float *obs)
{
    uint32_t faults = ready(torque, rt);
    if (torque == NULL) return faults | FFM_FAULT_NULL_ARG;
    if (faults == 0) faults = ffm_obs_check(obs);
    if (faults == 0) faults = act_from_obs(torque, rt, obs);
    if (faults != 0) safe_action(torque);
    return faults;
}
