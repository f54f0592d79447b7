#include "parity_common.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* File: "FFMPAR01", int32 n_state, int32 n_obs, then the four arrays of parity_data, little-endian. */
int parity_load(parity_data *d, const char *path)
{
    FILE *f = fopen(path, "rb");
    char magic[8];
    int ok;
    memset(d, 0, sizeof *d);
    if (f == NULL) { fprintf(stderr, "parity: cannot open %s\n", path); return -1; }
    ok = fread(magic, 1, 8, f) == 8 && memcmp(magic, "FFMPAR01", 8) == 0 &&
         fread(&d->n_state, 4, 1, f) == 1 && fread(&d->n_obs, 4, 1, f) == 1 && d->n_state >= 0 && d->n_obs >= 0;
    if (ok) {
        size_t ns = (size_t)d->n_state, no = (size_t)d->n_obs;
        d->states = malloc(ns * 41 * sizeof(double) + 1);
        d->state_act = malloc(ns * 6 * sizeof(float) + 1);
        d->obs = malloc(no * FFM_OBS_DIM * sizeof(float) + 1);
        d->obs_act = malloc(no * 6 * sizeof(float) + 1);
        ok = d->states && d->state_act && d->obs && d->obs_act &&
             fread(d->states, sizeof(double), ns * 41, f) == ns * 41 &&
             fread(d->state_act, sizeof(float), ns * 6, f) == ns * 6 &&
             fread(d->obs, sizeof(float), no * FFM_OBS_DIM, f) == no * FFM_OBS_DIM &&
             fread(d->obs_act, sizeof(float), no * 6, f) == no * 6;
    }
    fclose(f);
    if (!ok) { fprintf(stderr, "parity: %s is not a parity file\n", path); parity_free(d); return -1; }
    return 0;
}

void parity_free(parity_data *d)
{
    free(d->states); free(d->state_act); free(d->obs); free(d->obs_act);
    memset(d, 0, sizeof *d);
}

static void compare(parity_result *r, const ffm_runtime *rt, const float *torque, const float *want,
                    uint32_t faults, float *out, const float *ref)
{
    int j, bad = faults != 0;
    if (faults) r->n_fault++;
    for (j = 0; j < FFM_ACT_DIM; j++) {
        const float scale = rt->policy->mlp.action_scale[j];
        double e = fabs((double)rt->action[j] - (double)want[j]);
        double et = fabs((double)torque[j] - (double)want[j] * (double)scale);
        if (!(e <= FFM_PARITY_TOL) || !(et <= FFM_PARITY_TOL * scale)) bad = 1;
        if (e > r->max_err || e != e) r->max_err = e;
        if (et > r->max_err_torque || et != et) r->max_err_torque = et;
        if (ref) {
            double er = fabs((double)rt->action[j] - (double)ref[j]);
            if (!(er <= FFM_PARITY_TOL)) bad = 1;
            if (er > r->max_err_vs_ref || er != er) r->max_err_vs_ref = er;
        }
        if (out) out[j] = rt->action[j];
    }
    r->n++;
    r->n_fail += bad;
}

void parity_run(parity_result *r, const parity_data *d, const ffm_policy *p, float *out, const float *ref)
{
    static ffm_runtime rt;
    long i;
    memset(r, 0, sizeof *r);
    if (ffm_runtime_init(&rt, p) != 0) { r->n_fail = -1; return; }
    for (i = 0; i < d->n_state; i++) {
        ffm_state s;
        float t[FFM_ACT_DIM];
        uint32_t f;
        memcpy(&s, d->states + i * 41, sizeof s);
        f = ffm_act(t, &rt, &s);
        compare(r, &rt, t, d->state_act + i * 6, f, out ? out + i * 6 : NULL, ref ? ref + i * 6 : NULL);
    }
    for (i = 0; i < d->n_obs; i++) {
        float t[FFM_ACT_DIM];
        long k = d->n_state + i;
        uint32_t f = ffm_act_obs(t, &rt, d->obs + i * FFM_OBS_DIM);
        compare(r, &rt, t, d->obs_act + i * 6, f, out ? out + k * 6 : NULL, ref ? ref + k * 6 : NULL);
    }
}
