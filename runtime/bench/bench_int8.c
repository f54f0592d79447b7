/* C side of the int8 rows of `make bench-runtime`: the shipped policy's fp32 and int8 builds in one binary,
 * timed alternately in the same run (forward pass and full tick), and the action deviation of int8 against
 * fp32 over a recorded state set. Prints key=value lines for bench_runtime.py.
 *   bench_int8 STATES.f64 N     STATES.f64: N x 41 little-endian doubles (ffm_state order) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_common.h"
#include "ffm_policy.h"

const ffm_policy *ffm_policy_compiled_int8(void); /* ffm_policy_compiled.c built with the int8 header */

#define CALLS 20000
#define WARMUP 2000

static double samples[2][CALLS];
static volatile float sink;

static void report(const char *name, double *s)
{
    qsort(s, CALLS, sizeof s[0], bench_cmp_double);
    printf("%s_median_us=%.3f\n%s_p99_us=%.3f\n", name, s[CALLS / 2] / 1e3, name, s[CALLS * 99 / 100] / 1e3);
}

int main(int argc, char **argv)
{
    static ffm_runtime rt[2];
    static ffm_state states[20000];
    const ffm_policy *p[2] = {ffm_policy_compiled(), ffm_policy_compiled_int8()};
    const char *names[2] = {"fp32", "int8"};
    long n, n_used = 0, i;
    double sum = 0.0, dmax = 0.0;
    long arg_max = -1;
    int j, k, r;
    n = bench_read_states(states, 20000, argc, argv, "bench_int8");
    if (n < 0) return 2;
    for (k = 0; k < 2; k++) {
        if (ffm_runtime_init(&rt[k], p[k]) != 0) { fprintf(stderr, "bench_int8: the %s policy fails its checks\n", names[k]); return 1; }
    }
    if (p[0]->weights != FFM_WEIGHTS_FP32 || p[1]->weights != FFM_WEIGHTS_INT8) { fprintf(stderr, "bench_int8: wrong headers\n"); return 1; }

    /* deviation: both builds on every state both accept; |a_int8 - a_fp32| over the 6 actions */
    for (i = 0; i < n; i++) {
        float t[2][FFM_ACT_DIM];
        uint32_t fa = ffm_act(t[0], &rt[0], &states[i]), fb = ffm_act(t[1], &rt[1], &states[i]);
        if (fa != fb) { fprintf(stderr, "bench_int8: state %ld: faults 0x%x (fp32) vs 0x%x (int8)\n", i, (unsigned)fa, (unsigned)fb); return 1; }
        if (fa != 0u) continue;
        for (j = 0; j < FFM_ACT_DIM; j++) {
            double d = fabs((double)rt[1].action[j] - (double)rt[0].action[j]);
            sum += d;
            if (d > dmax) { dmax = d; arg_max = i; }
        }
        n_used++;
    }
    printf("dev_states=%ld\ndev_mean=%.6f\ndev_max=%.6f\ndev_argmax=%ld\n", n_used, n_used ? sum / (6.0 * (double)n_used) : 0.0, dmax, arg_max);

    /* timing: the two builds alternate call by call over the same states, so load hits both alike */
    for (r = 0; r < 2; r++) {       /* r = 0: forward pass only, r = 1: full tick (ffm_act) */
        for (i = -WARMUP; i < CALLS; i++) {
            const ffm_state *s = &states[(i < 0 ? -i : i) % n];
            float obs[FFM_OBS_DIM], a[FFM_ACT_DIM];
            ffm_obs_build(obs, s);
            for (k = 0; k < 2; k++) {
                double t0 = bench_now_ns();
                if (r == 0) {
                    if (k == 0) ffm_mlp_forward(a, &p[0]->mlp, obs, &rt[0].ws);
                    else ffm_mlp_q8_forward(a, &p[1]->mlp, &p[1]->q8, obs, &rt[1].ws);
                } else {
                    ffm_act(a, &rt[k], s);
                }
                if (i >= 0) samples[k][i] = bench_now_ns() - t0;
                sink = a[0];
            }
        }
        for (k = 0; k < 2; k++) {
            char name[32];
            snprintf(name, sizeof name, "%s_%s", names[k], r == 0 ? "forward" : "act");
            report(name, samples[k]);
        }
    }
    printf("fp32_weights_bytes=%ld\n", 4L * (43 * 400 + 400 + 400 * 300 + 300 + 300 * 6 + 6 + 2 * 43 + 6));
    printf("int8_weights_bytes=%ld\n", 300L * 400L + 4L * (43 * 400 + 400 + 300 + 300 + 300 * 6 + 6 + 2 * 43 + 6));
    printf("runtime_bytes=%lu\n", (unsigned long)sizeof(ffm_runtime));
    return 0;
}
