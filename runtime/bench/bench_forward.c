/* C side of `make bench-runtime`: forward-pass latency of the two weight layouts, the full tick, and the
 * machine's compute and memory ceilings for a roofline. Prints key=value lines for bench_runtime.py. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_common.h"
#include "ffm_policy.h"

#define CALLS 20000
#define WARMUP 2000

static double samples[3][CALLS];

static void report(const char *name, double *smp)
{
    qsort(smp, CALLS, sizeof smp[0], bench_cmp_double);
    printf("%s_median_us=%.3f\n%s_p99_us=%.3f\n", name, smp[CALLS / 2] / 1e3, name,
           smp[CALLS * 99 / 100] / 1e3);
}

/* PyTorch's own layout, w[out][in], one dot product per output: the baseline the core's layout beats. */
static void linear_rowmajor(float *out, const float *x, const float *w, const float *b, int n, int d)
{
    int i, j;
    for (j = 0; j < d; j++) {
        float s = b[j];
        const float *wj = w + (size_t)j * (size_t)n;
        for (i = 0; i < n; i++) s += wj[i] * x[i];
        out[j] = s;
    }
}

static float *transpose(const float *w, int n, int d) /* [n][d] -> [d][n] */
{
    float *t = malloc((size_t)n * (size_t)d * sizeof *t);
    int i, j;
    for (i = 0; i < n; i++)
        for (j = 0; j < d; j++) t[(size_t)j * (size_t)n + (size_t)i] = w[(size_t)i * (size_t)d + (size_t)j];
    return t;
}

static volatile float sink;

int main(void)
{
    const ffm_policy *p = ffm_policy_compiled();
    const ffm_mlp *m = &p->mlp;
    static ffm_runtime rt;
    ffm_state s;
    float obs[FFM_OBS_DIM], a[FFM_ACT_DIM], t[FFM_ACT_DIM], h1[FFM_HIDDEN1], h2[FFM_HIDDEN2], x[FFM_OBS_DIM];
    float *w1r = transpose(m->w1, m->n_in, m->n_h1), *w2r = transpose(m->w2, m->n_h1, m->n_h2),
          *w3r = transpose(m->w3, m->n_h2, m->n_out);
    int i, k;

    if (ffm_runtime_init(&rt, p) != 0) { fprintf(stderr, "bench: policy fails its checks\n"); return 1; }
    memset(&s, 0, sizeof s);
    s.ee_pos[2] = 2.675; s.ee_quat[0] = 1; s.target_pos[0] = 0.8; s.target_pos[2] = 1.6;
    s.target_quat[0] = 0.7071; s.target_quat[2] = 0.7071; s.obstacle_pos[0] = 1.5; s.obstacle_pos[2] = 1;
    ffm_obs_build(obs, &s);

    /* The core's forward pass and its whole tick (the same weights) alternate call by call, so a burst of load
     * on a shared machine hits both alike (timed one after the other, a 2-core machine at load 5 once put the
     * forward pass at 23 us against 10 us for the tick that contains it). The row-major copy is timed on its
     * own: interleaved, its 559 KB pass through the cache between the core's calls (18.7 us instead of 12.5). */
    for (i = -WARMUP; i < CALLS; i++) {
        double t0;
        obs[0] = (float)(i & 7) * 0.01f; /* a changing input keeps the call from being hoisted */
        t0 = bench_now_ns();                   /* input-major axpy: the core's layout */
        ffm_mlp_forward(a, m, obs, &rt.ws);
        if (i >= 0) samples[0][i] = bench_now_ns() - t0;
        sink = a[0];
        s.joint_pos[0] = (double)(i & 7) * 0.01;
        t0 = bench_now_ns();                   /* the whole tick: guards + observation builder + forward + checks */
        ffm_act(t, &rt, &s);
        if (i >= 0) samples[2][i] = bench_now_ns() - t0;
        sink = t[0];
    }
    for (i = -WARMUP; i < CALLS; i++) { /* row-major dot products */
        double t0;
        obs[0] = (float)(i & 7) * 0.01f;
        t0 = bench_now_ns();
        for (k = 0; k < m->n_in; k++) x[k] = (obs[k] - m->obs_mean[k]) / m->obs_std[k];
        linear_rowmajor(h1, x, w1r, m->b1, m->n_in, m->n_h1);
        ffm_relu(h1, m->n_h1);
        linear_rowmajor(h2, h1, w2r, m->b2, m->n_h1, m->n_h2);
        ffm_relu(h2, m->n_h2);
        linear_rowmajor(a, h2, w3r, m->b3, m->n_h2, m->n_out);
        for (k = 0; k < m->n_out; k++) a[k] = tanhf(a[k]);
        if (i >= 0) samples[1][i] = bench_now_ns() - t0;
        sink = a[0];
    }
    report("c_axpy", samples[0]);
    report("c_rowmajor", samples[1]);
    report("c_act", samples[2]);
    {   /* compute ceiling: independent multiply-adds over a register-sized block the compiler vectorizes */
        static float acc[64];
        const float mul = 0.999999f, add = 1e-7f;
        long reps = 2000000;
        double t0;
        for (k = 0; k < 64; k++) acc[k] = (float)k;
        t0 = bench_now_ns();
        for (i = 0; i < reps; i++)
            for (k = 0; k < 64; k++) acc[k] = acc[k] * mul + add;
        sink = acc[3];
        printf("peak_gflops=%.3f\n", 2.0 * 64 * (double)reps / (bench_now_ns() - t0));
    }
    {   /* memory ceilings: streaming reads of a weights-sized (cache) and a 64 MiB (DRAM) buffer */
        size_t sizes[2] = {(size_t)(m->n_in * m->n_h1 + m->n_h1 * m->n_h2 + m->n_h2 * m->n_out), 16u << 20};
        const char *names[2] = {"bw_weights_gbs", "bw_dram_gbs"};
        int b;
        for (b = 0; b < 2; b++) {
            size_t n = sizes[b], j;
            float *buf = malloc(n * sizeof *buf), sum[16] = {0};
            long reps = (long)(400000000 / n) + 1, r;
            double t0;
            for (j = 0; j < n; j++) buf[j] = 1e-3f;
            t0 = bench_now_ns();
            for (r = 0; r < reps; r++)
                for (j = 0; j + 16 <= n; j += 16)
                    for (k = 0; k < 16; k++) sum[k] += buf[j + (size_t)k];
            sink = sum[5];
            printf("%s=%.3f\n", names[b], (double)reps * (double)n * 4.0 / (bench_now_ns() - t0));
            free(buf);
        }
    }
    printf("flops_per_call=%ld\n", 2L * (m->n_in * m->n_h1 + m->n_h1 * m->n_h2 + m->n_h2 * m->n_out));
    printf("weights_bytes=%ld\n", 4L * (m->n_in * m->n_h1 + m->n_h1 + m->n_h1 * m->n_h2 + m->n_h2 +
                                       m->n_h2 * m->n_out + m->n_out + 2 * m->n_in + m->n_out));
    printf("workspace_bytes=%lu\n", (unsigned long)sizeof(ffm_runtime));
    free(w1r); free(w2r); free(w3r);
    return 0;
}
