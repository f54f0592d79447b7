#include "ffm_mlp.h"

#include <math.h>
#include <stddef.h>
#include "ffm_faults.h"

/* One block step: out[0..7] += x0 w0 + x1 w1 + x2 w2 + x3 w3. Eight independent, straight-line
 * statements are what GCC's and Clang's basic-block (SLP) vectorizer turn into SIMD at plain -O2, where
 * GCC 12 does not vectorize a loop of unknown trip count (its "very cheap" cost model). */
#define FFM_AXPY4(k) o[k] += x0 * w0[k] + x1 * w1[k] + x2 * w2[k] + x3 * w3[k]

void ffm_linear(float *restrict out, const float *restrict x, const float *restrict w,
                const float *restrict b, int n, int d)
{
    int i, j;
    for (j = 0; j < d; j++) out[j] = b[j];
    /* i outer, j inner over input-major w: every weight is read once, sequentially. Four inputs per pass
     * cut the loads and stores of out by four; the summation order is fixed by this code (no -ffast-math),
     * so every target computes the same floats (x86 and ARM builds agree bit for bit in the parity test). */
    for (i = 0; i + 4 <= n; i += 4) {
        const float x0 = x[i], x1 = x[i + 1], x2 = x[i + 2], x3 = x[i + 3];
        const float *restrict w0 = w + (size_t)i * (size_t)d;
        const float *restrict w1 = w0 + d, *restrict w2 = w1 + d, *restrict w3 = w2 + d;
        for (j = 0; j + 8 <= d; j += 8) {
            float *restrict o = out + j;
            FFM_AXPY4(0); FFM_AXPY4(1); FFM_AXPY4(2); FFM_AXPY4(3);
            FFM_AXPY4(4); FFM_AXPY4(5); FFM_AXPY4(6); FFM_AXPY4(7);
            w0 += 8; w1 += 8; w2 += 8; w3 += 8;
        }
        for (; j < d; j++) {
            out[j] += x0 * w0[0] + x1 * w1[0] + x2 * w2[0] + x3 * w3[0];
            w0++; w1++; w2++; w3++;
        }
    }
    for (; i < n; i++) { /* the remaining 0-3 inputs, one axpy each */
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
