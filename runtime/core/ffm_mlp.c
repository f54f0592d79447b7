#include "ffm_mlp.h"

#include <math.h>
#include <stddef.h>
#include "ffm_faults.h"

void ffm_linear(float *restrict out, const float *restrict x, const float *restrict w,
                const float *restrict b, int n, int d)
{
    int i, j;
    for (j = 0; j < d; j++) out[j] = b[j];
    /* i outer, j inner: w is read once, sequentially, and the inner loop is an axpy the
     * vectorizer turns into SIMD multiply-adds (row-major dot products measured ~3x slower). */
    for (i = 0; i < n; i++) {
        const float xi = x[i];
        const float *restrict wi = w + (size_t)i * (size_t)d;
        for (j = 0; j < d; j++) out[j] += xi * wi[j];
    }
}

void ffm_relu(float *x, int n)
{
    int i;
    for (i = 0; i < n; i++) x[i] = x[i] > 0.0f ? x[i] : 0.0f;
}

uint32_t ffm_mlp_forward(float *action, const ffm_mlp *m, const float *obs, ffm_mlp_workspace *ws)
{
    int i;
    if (action == NULL || m == NULL || obs == NULL || ws == NULL || m->obs_mean == NULL ||
        m->obs_std == NULL || m->w1 == NULL || m->b1 == NULL || m->w2 == NULL || m->b2 == NULL ||
        m->w3 == NULL || m->b3 == NULL)
        return FFM_FAULT_NULL_ARG;
    if (m->n_in < 1 || m->n_in > FFM_MLP_MAX_IN || m->n_h1 < 1 || m->n_h1 > FFM_MLP_MAX_H1 ||
        m->n_h2 < 1 || m->n_h2 > FFM_MLP_MAX_H2 || m->n_out < 1 || m->n_out > FFM_MLP_MAX_OUT)
        return FFM_FAULT_POLICY_SHAPE;

    for (i = 0; i < m->n_in; i++) ws->x[i] = (obs[i] - m->obs_mean[i]) / m->obs_std[i];
    ffm_linear(ws->h1, ws->x, m->w1, m->b1, m->n_in, m->n_h1);
    ffm_relu(ws->h1, m->n_h1);
    ffm_linear(ws->h2, ws->h1, m->w2, m->b2, m->n_h1, m->n_h2);
    ffm_relu(ws->h2, m->n_h2);
    ffm_linear(action, ws->h2, m->w3, m->b3, m->n_h2, m->n_out);
    for (i = 0; i < m->n_out; i++) action[i] = tanhf(action[i]);
    return 0;
}
