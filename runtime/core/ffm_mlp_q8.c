#include "ffm_mlp_q8.h"

#include <math.h>
#include <stddef.h>
#include "ffm_faults.h"

/* Bit-exact builds: no fused multiply-add in the float parts (see ffm_mlp.c). */
#if !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

void ffm_q8_quantize_relu(int16_t *restrict xq, float *sx, const float *restrict x, int n)
{
    float m = 0.0f;
    int i;
    for (i = 0; i < n; i++) {
        m = (x[i] > m) ? x[i] : m;
    }
    if (m > 0.0f) {
        const float inv = 255.0f / m; /* 0 when m is +Inf: every xq is then 0 and *sx is Inf */
        for (i = 0; i < n; i++) {
            const float v = (x[i] * inv) + 0.5f;
            if (!(v >= 1.0f)) {          /* also NaN (Inf * 0) */
                xq[i] = 0;
            } else if (v >= 255.0f) {
                xq[i] = 255;
            } else {
                xq[i] = (int16_t)v;      /* truncation of v + 0.5: round half up */
            }
        }
        *sx = m / 255.0f;
    } else {
        for (i = 0; i < n; i++) {
            xq[i] = 0;
        }
        *sx = 0.0f;
    }
}

/* Blocks of 32 products, summed exactly: integer addition is associative, so the compiler may vectorize and
 * reorder it at will without changing a bit. The activations are int16 (0..255) and the weights widened to
 * int16 so that the sum is the multiply-add pattern of every SIMD ISA (SSE2 pmaddwd, NEON smlal); a fixed
 * trip count of 32 is what GCC's -O2 cost model vectorizes (gcc 12 -O2, layer 2 alone: 7.6 us against 16 us
 * for blocks of 16 uint8 and 37 us for a plain loop; runtime/README.md). */
void ffm_q8_linear_w8a8(float *restrict out, const int16_t *restrict xq, float sx, const int8_t *restrict q,
                        const float *restrict s, const float *restrict b, int n, int d)
{
    int i;
    int j;
    int k;
    for (j = 0; j < d; j++) {
        const int8_t *restrict qj = &q[(size_t)j * (size_t)n];
        int32_t acc = 0;
        for (i = 0; (i + 32) <= n; i += 32) {
            int32_t part = 0;
            for (k = 0; k < 32; k++) {
                part += (int32_t)xq[i + k] * (int32_t)(int16_t)qj[i + k];
            }
            acc += part;
        }
        for (; i < n; i++) {
            acc += (int32_t)xq[i] * (int32_t)qj[i];
        }
        out[j] = ((float)acc * (sx * s[j])) + b[j];
    }
}

uint32_t ffm_mlp_q8_forward(float *action, const ffm_mlp *m, const ffm_mlp_q8 *q, const float *obs,
                            ffm_mlp_workspace *ws)
{
    uint32_t faults = 0u;
    int i;
    if ((action == NULL) || (m == NULL) || (q == NULL) || (obs == NULL) || (ws == NULL) || (m->obs_mean == NULL) ||
        (m->obs_std == NULL) || (m->w1 == NULL) || (m->b1 == NULL) || (q->w2q == NULL) || (q->w2_scale == NULL) ||
        (m->b2 == NULL) || (m->w3 == NULL) || (m->b3 == NULL)) {
        faults = FFM_FAULT_NULL_ARG;
    } else if ((m->n_in < 1) || (m->n_in > FFM_MLP_MAX_IN) || (m->n_h1 < 1) || (m->n_h1 > FFM_MLP_MAX_H1) ||
               (m->n_h2 < 1) || (m->n_h2 > FFM_MLP_MAX_H2) || (m->n_out < 1) || (m->n_out > FFM_MLP_MAX_OUT)) {
        faults = FFM_FAULT_POLICY_SHAPE;
    } else {
        float sx;
        for (i = 0; i < m->n_in; i++) {
            ws->x[i] = (obs[i] - m->obs_mean[i]) / m->obs_std[i];
        }
        ffm_linear(ws->h1, ws->x, m->w1, m->b1, m->n_in, m->n_h1);
        for (i = 0; i < m->n_h1; i++) {
            if (isfinite(ws->h1[i]) == 0) {
                faults = FFM_FAULT_OUTPUT_NONFINITE; /* the ReLU would turn a NaN into 0: say it here */
            }
        }
        ffm_relu(ws->h1, m->n_h1);
        ffm_q8_quantize_relu(ws->hq, &sx, ws->h1, m->n_h1);
        if (faults != 0u) {
            /* refused above: action untouched */
        } else {
            ffm_q8_linear_w8a8(ws->h2, ws->hq, sx, q->w2q, q->w2_scale, m->b2, m->n_h1, m->n_h2);
            ffm_relu(ws->h2, m->n_h2);
            ffm_linear(action, ws->h2, m->w3, m->b3, m->n_h2, m->n_out);
            for (i = 0; i < m->n_out; i++) {
                action[i] = ffm_tanhf(action[i]);
            }
        }
    }
    return faults;
}
