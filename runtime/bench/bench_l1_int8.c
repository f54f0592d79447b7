/* make bench-l1-int8: the measured trade-off of layer 1 int8 (runtime/README.md, "int8", "Layer 1 int8"), not a
 * shipped build. Layer 1 (43 x 400) of the shipped policy, on the normalized observations of recorded states:
 * fp32 ffm_linear against an int8 weight-only kernel with fp32 activations (one scale per input, i.e. per row of
 * the input-major w1, folded into x; the weights widened to float inside the same blocks-of-four, eight-outputs
 * SLP pattern as ffm_linear, so one output's sum keeps ffm_linear's order), timed alternately call by call in
 * one run, and the deviation of layer 1's output. Prints key=value lines.
 *   bench_l1_int8 STATES.f64 N     STATES.f64: N x 41 little-endian doubles (ffm_state order) */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "bench_common.h"
#include "ffm_policy.h"

#define CALLS 20000
#define WARMUP 2000
#define NMAX 20000
#define N_IN 43
#define N_H1 400

#define FFM_AXPY4_Q8(k) (o[(k)] += ((((x0 * (float)q0[(k)]) + (x1 * (float)q1[(k)])) + (x2 * (float)q2[(k)])) + \
                                     (x3 * (float)q3[(k)])))

/* out[d] = b[d] + sum_i xs[i] * q[i][d], q int8 input-major, xs = x * s (the per-input scale folded in) */
static void linear_w8(float *restrict out, const float *restrict xs, const int8_t *restrict q,
                      const float *restrict b, int n, int d)
{
    int i, j;
    for (j = 0; j < d; j++) out[j] = b[j];
    for (i = 0; (i + 4) <= n; i += 4) {
        const float x0 = xs[i], x1 = xs[i + 1], x2 = xs[i + 2], x3 = xs[i + 3];
        const int8_t *restrict q0 = &q[(size_t)i * (size_t)d];
        const int8_t *restrict q1 = &q0[d];
        const int8_t *restrict q2 = &q1[d];
        const int8_t *restrict q3 = &q2[d];
        for (j = 0; (j + 8) <= d; j += 8) {
            float *restrict o = &out[j];
            FFM_AXPY4_Q8(0); FFM_AXPY4_Q8(1); FFM_AXPY4_Q8(2); FFM_AXPY4_Q8(3);
            FFM_AXPY4_Q8(4); FFM_AXPY4_Q8(5); FFM_AXPY4_Q8(6); FFM_AXPY4_Q8(7);
            q0 = &q0[8]; q1 = &q1[8]; q2 = &q2[8]; q3 = &q3[8];
        }
        for (; j < d; j++) {
            out[j] += (((x0 * (float)q0[0]) + (x1 * (float)q1[0])) + (x2 * (float)q2[0])) + (x3 * (float)q3[0]);
            q0 = &q0[1]; q1 = &q1[1]; q2 = &q2[1]; q3 = &q3[1];
        }
    }
    for (; i < n; i++) {
        const float xi = xs[i];
        const int8_t *restrict qi = &q[(size_t)i * (size_t)d];
        for (j = 0; j < d; j++) out[j] += xi * (float)qi[j];
    }
}

static ffm_state states[NMAX];
static float xn[NMAX][N_IN];
static int8_t w1q[N_IN * N_H1];
static float w1s[N_IN];
static double samples[2][CALLS];
static volatile float sink;

int main(int argc, char **argv)
{
    const ffm_policy *p = ffm_policy_compiled();
    const ffm_mlp *m = &p->mlp;
    float h[2][N_H1], xs[N_IN], obs[FFM_OBS_DIM];
    long n, n_used = 0, i;
    double sum = 0.0, dmax = 0.0, hmax = 0.0;
    int j, k;
    if (p->weights != FFM_WEIGHTS_FP32 || m->n_in != N_IN || m->n_h1 != N_H1) {
        fprintf(stderr, "bench_l1_int8: needs the fp32 %d-%d header\n", N_IN, N_H1); return 1; }
    n = bench_read_states(states, NMAX, argc, argv, "bench_l1_int8");
    if (n < 0) return 2;

    /* per-input symmetric quantization of the input-major w1 (row i: the 400 weights of input i) */
    for (i = 0; i < N_IN; i++) {
        float amax = 0.0f;
        for (j = 0; j < N_H1; j++) amax = fmaxf(amax, fabsf(m->w1[i * N_H1 + j]));
        w1s[i] = amax > 0.0f ? amax / 127.0f : 1.0f;
        for (j = 0; j < N_H1; j++) w1q[i * N_H1 + j] = (int8_t)lrintf(m->w1[i * N_H1 + j] / w1s[i]);
    }
    /* the normalized observation of every state the builder accepts */
    for (i = 0; i < n; i++) {
        if (ffm_obs_build(obs, &states[i]) != 0u) continue;
        for (k = 0; k < N_IN; k++) xn[n_used][k] = (obs[k] - m->obs_mean[k]) / m->obs_std[k];
        n_used++;
    }
    if (n_used == 0) { fprintf(stderr, "bench_l1_int8: no accepted state in %s\n", argv[1]); return 1; }
    for (i = 0; i < n_used; i++) {
        for (k = 0; k < N_IN; k++) xs[k] = xn[i][k] * w1s[k];
        ffm_linear(h[0], xn[i], m->w1, m->b1, N_IN, N_H1);
        linear_w8(h[1], xs, w1q, m->b1, N_IN, N_H1);
        for (j = 0; j < N_H1; j++) {
            double d = fabs((double)h[1][j] - (double)h[0][j]);
            sum += d;
            dmax = d > dmax ? d : dmax;
            hmax = fabs((double)h[0][j]) > hmax ? fabs((double)h[0][j]) : hmax;
        }
    }
    printf("states=%ld\nh1_dev_mean=%.6g\nh1_dev_max=%.6g\nh1_abs_max=%.6g\n", n_used,
           sum / ((double)n_used * N_H1), dmax, hmax);

    for (i = -WARMUP; i < CALLS; i++) {
        const float *x = xn[(i < 0 ? -i : i) % n_used];
        double t0, t1, t2;
        t0 = bench_now_ns();
        ffm_linear(h[0], x, m->w1, m->b1, N_IN, N_H1);
        t1 = bench_now_ns();
        for (k = 0; k < N_IN; k++) xs[k] = x[k] * w1s[k];
        linear_w8(h[1], xs, w1q, m->b1, N_IN, N_H1);
        t2 = bench_now_ns();
        sink = h[0][i & 255] + h[1][i & 255];
        if (i >= 0) { samples[0][i] = t1 - t0; samples[1][i] = t2 - t1; }
    }
    for (k = 0; k < 2; k++) qsort(samples[k], CALLS, sizeof samples[k][0], bench_cmp_double);
    printf("fp32_l1_median_us=%.3f\nfp32_l1_p99_us=%.3f\n", samples[0][CALLS / 2] / 1e3, samples[0][CALLS * 99 / 100] / 1e3);
    printf("int8_l1_median_us=%.3f\nint8_l1_p99_us=%.3f\n", samples[1][CALLS / 2] / 1e3, samples[1][CALLS * 99 / 100] / 1e3);
    printf("ratio=%.3f\n", samples[1][CALLS / 2] / samples[0][CALLS / 2]);
    printf("fp32_l1_bytes=%d\nint8_l1_bytes=%d\n", 4 * N_IN * N_H1, N_IN * N_H1 + 4 * N_IN);
    return 0;
}
