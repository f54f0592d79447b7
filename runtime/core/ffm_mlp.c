#include "ffm_mlp.h"

#include <math.h>
#include <stddef.h>
#include "ffm_faults.h"

/* Bit-exact builds (runtime/README.md): a multiply-add must never be fused into an FMA, or the torques
 * depend on the compiler and the FPU. ISO C's pragma for compilers that honour it (clang); GCC ignores
 * it (and warns), and needs -ffp-contract=off, which the build passes and the datasheet requires. */
#if !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* One block step: o[k] = o[k] + ((((x0 w0[k]) + x1 w1[k]) + x2 w2[k]) + x3 w3[k]), in exactly this order.
 * Eight independent, straight-line statements are what GCC's and Clang's basic-block (SLP) vectorizer turn
 * into SIMD at plain -O2, where GCC 12 does not vectorize a loop of unknown trip count (its "very cheap"
 * cost model). Vectorizing runs outputs side by side and never reorders one output's sum. */
#define FFM_AXPY4(k) (o[(k)] += ((((x0 * w0[(k)]) + (x1 * w1[(k)])) + (x2 * w2[(k)])) + (x3 * w3[(k)])))

void ffm_linear(float *restrict out, const float *restrict x, const float *restrict w,
                const float *restrict b, int n, int d)
{
    int i;
    int j;
    for (j = 0; j < d; j++) {
        out[j] = b[j];
    }
    /* i outer, j inner over input-major w: every weight is read once, sequentially. Four inputs per pass
     * cut the loads and stores of out by four. The summation order of each output is fixed by this code:
     * b, then the inputs in blocks of four (each block summed left to right, then added), then the 0-3 last
     * inputs one at a time. No -ffast-math, no contraction: every target computes the same floats. */
    for (i = 0; (i + 4) <= n; i += 4) {
        const float x0 = x[i];
        const float x1 = x[i + 1];
        const float x2 = x[i + 2];
        const float x3 = x[i + 3];
        const float *restrict w0 = &w[(size_t)i * (size_t)d];
        const float *restrict w1 = &w0[d];
        const float *restrict w2 = &w1[d];
        const float *restrict w3 = &w2[d];
        for (j = 0; (j + 8) <= d; j += 8) {
            float *restrict o = &out[j];
            FFM_AXPY4(0); FFM_AXPY4(1); FFM_AXPY4(2); FFM_AXPY4(3);
            FFM_AXPY4(4); FFM_AXPY4(5); FFM_AXPY4(6); FFM_AXPY4(7);
            w0 = &w0[8]; w1 = &w1[8]; w2 = &w2[8]; w3 = &w3[8];
        }
        for (; j < d; j++) {
            out[j] += (((x0 * w0[0]) + (x1 * w1[0])) + (x2 * w2[0])) + (x3 * w3[0]);
            w0 = &w0[1]; w1 = &w1[1]; w2 = &w2[1]; w3 = &w3[1];
        }
    }
    for (; i < n; i++) { /* the remaining 0-3 inputs, one axpy each */
        const float xi = x[i];
        const float *restrict wi = &w[(size_t)i * (size_t)d];
        for (j = 0; j < d; j++) {
            out[j] += xi * wi[j];
        }
    }
}

void ffm_relu(float *x, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        x[i] = (x[i] > 0.0f) ? x[i] : 0.0f;
    }
}

/* tanh without libm: every libm has its own tanhf (glibc's differs between x86-64 and aarch64 in the last
 * bit: it is built with contraction there), so the core computes it itself, in double, from +, -, *, /
 * only, and rounds once to float. tanh(x) = e / (e + 2) with e = expm1(2|x|); expm1 by reduction
 * 2|x| = k ln2 + r, |r| <= ln2 / 2, and the degree-14 Taylor polynomial in nested form (truncation below 1e-18 relative).
 * For |x| >= 10, tanh(x) rounds to +-1 in float (it does from 9.02 on). NaN in, NaN out (the output
 * guard catches it); -0 stays -0. Accuracy: correctly rounded (<= 0.5 float ulp from double tanh) on
 * every 7th float up to 11 of both signs, checked; glibc's tanhf differs from it in 5 % of them, by 1 ulp. */
float ffm_tanhf(float xf)
{
    const double ln2_hi = 6.93147180369123816490e-01; /* fdlibm's split: k * ln2_hi is exact for k < 2^11 */
    const double ln2_lo = 1.90821492927058770002e-10;
    double ax = fabs((double)xf);
    double y;
    if (isnan(xf) != 0) {
        y = (double)xf;
    } else if (ax >= 10.0) {
        y = 1.0;
    } else {
        double t = 2.0 * ax;                       /* in [0, 20) */
        int k = (int)((t / ln2_hi) + 0.5);         /* round to nearest, t >= 0; k <= 29 */
        double r = (t - ((double)k * ln2_hi)) - ((double)k * ln2_lo);
        double p = 1.0;
        double two_k = 1.0;
        double em1;
        int m;
        for (m = 14; m >= 2; m--) {                /* p = 1 + r/2 (1 + r/3 (... (1 + r/14))) */
            p = 1.0 + ((r / (double)m) * p);
        }
        em1 = p * r;                               /* expm1(r) */
        for (m = 0; m < k; m++) {
            two_k = two_k * 2.0;                   /* exact */
        }
        em1 = (two_k * em1) + (two_k - 1.0);       /* expm1(t) = 2^k (expm1(r) + 1) - 1 */
        y = em1 / (em1 + 2.0);
    }
    return (float)((signbit(xf) != 0) ? -y : y);
}

uint32_t ffm_mlp_forward(float *action, const ffm_mlp *m, const float *obs, ffm_mlp_workspace *ws)
{
    uint32_t faults = 0u;
    int i;
    if ((action == NULL) || (m == NULL) || (obs == NULL) || (ws == NULL) || (m->obs_mean == NULL) ||
        (m->obs_std == NULL) || (m->w1 == NULL) || (m->b1 == NULL) || (m->w2 == NULL) || (m->b2 == NULL) || (m->w3 == NULL) || (m->b3 == NULL)) {
        faults = FFM_FAULT_NULL_ARG;
    } else if ((m->n_in < 1) || (m->n_in > FFM_MLP_MAX_IN) || (m->n_h1 < 1) || (m->n_h1 > FFM_MLP_MAX_H1) ||
               (m->n_h2 < 1) || (m->n_h2 > FFM_MLP_MAX_H2) || (m->n_out < 1) || (m->n_out > FFM_MLP_MAX_OUT)) {
        faults = FFM_FAULT_POLICY_SHAPE;
    } else {
        for (i = 0; i < m->n_in; i++) {
            ws->x[i] = (obs[i] - m->obs_mean[i]) / m->obs_std[i];
        }
        ffm_linear(ws->h1, ws->x, m->w1, m->b1, m->n_in, m->n_h1);
        ffm_relu(ws->h1, m->n_h1);
        ffm_linear(ws->h2, ws->h1, m->w2, m->b2, m->n_h1, m->n_h2);
        ffm_relu(ws->h2, m->n_h2);
        ffm_linear(action, ws->h2, m->w3, m->b3, m->n_h2, m->n_out);
        for (i = 0; i < m->n_out; i++) {
            action[i] = ffm_tanhf(action[i]);
        }
    }
    return faults;
}
