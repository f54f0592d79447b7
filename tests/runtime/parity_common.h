/* Parity with PyTorch: the C runtime against reference actions that PyTorch computed for the same inputs.
 * Shared by the cmocka test (x86) and the plain runner that also runs on 32-bit ARM under qemu-arm. */
#ifndef FFM_PARITY_COMMON_H
#define FFM_PARITY_COMMON_H

#include <stdint.h>
#include "ffm_policy.h"

/* Max |action_C - action_torch| on the tanh output in [-1, 1]; torques are held to this times the scale. */
#define FFM_PARITY_TOL 1e-5

typedef struct {
    int32_t n_state, n_obs;
    double *states;      /* [n_state][41], ffm_state order: run through the observation builder */
    float *state_act;    /* [n_state][6], torch action (tanh output) */
    float *obs;          /* [n_obs][43], observation vectors fed directly */
    float *obs_act;      /* [n_obs][6] */
} parity_data;

typedef struct {
    long n, n_fail, n_fault;
    double max_err, max_err_torque; /* vs torch */
    double max_err_vs_ref;          /* vs another C build's actions (ARM vs x86), when given */
} parity_result;

int parity_load(parity_data *d, const char *path);   /* 0 ok; the file comes from make_parity_cases.py */
void parity_free(parity_data *d);
/* actions_out: NULL or [(n_state + n_obs)][6]; ref: NULL or another build's actions to compare with. */
void parity_run(parity_result *r, const parity_data *d, const ffm_policy *p, float *actions_out, const float *ref);

#endif
