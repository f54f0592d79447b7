/* The runtime: a checked policy plus the caller-owned workspace, and the one call a flight loop makes.
 *   ffm_runtime rt;                                 (caller-owned: static, stack or a struct member)
 *   if (ffm_runtime_init(&rt, ffm_policy_compiled()) != 0) -> refuse to fly this policy
 *   faults = ffm_act(torque, &rt, &state);          (each tick; faults != 0 -> torque is all zero)
 * No heap, no globals: two runtimes (two policies, two threads) never touch each other. */
#ifndef FFM_POLICY_H
#define FFM_POLICY_H

#include <stdint.h>
#include "ffm_faults.h"
#include "ffm_mlp.h"
#include "ffm_mlp_q8.h"
#include "ffm_obs.h"

#define FFM_ACT_DIM 6
#define FFM_HIDDEN1 400
#define FFM_HIDDEN2 300

/* Which build of the actor a header holds (FFM_POLICY_HEADER_FORMAT 1 and 2). */
#define FFM_WEIGHTS_FP32 0     /* every layer fp32: mlp alone */
#define FFM_WEIGHTS_INT8 1     /* int8 layer 2 in q8 (mlp.w2 is NULL), fp32 layers 1 and 3 in mlp */

/* What the actor's six outputs command (FFM_POLICY_ACTION of a header; docs/checkpoint_format.md): ffm_act writes
 * action * action_scale either way, and the flight controller that flies it must be the one for its kind
 * (ffm-flight: mlp and mlp-hold fly torque policies, mlp-rate the two joint-rate kinds, each refusing the others). */
#define FFM_ACTION_TORQUE 0        /* joint torques, Nm (the paper's): action_scale the effort limits */
#define FFM_ACTION_JOINT_RATE 1    /* a joint-rate reference, rad/s, that the C rate loop executes */
#define FFM_ACTION_JOINT_RATE_RESIDUAL 2  /* rad/s added to hold-avoid's own task rates, the sum executed as 1 */

/* What an exported header describes (see docs/checkpoint_format.md, "header format"). */
typedef struct {
    ffm_mlp mlp;
    int layout_version;        /* FFM_POLICY_LAYOUT_VERSION of the header */
    uint32_t layout_hash;      /* FFM_POLICY_LAYOUT_HASH */
    uint32_t crc32;            /* FFM_POLICY_CRC32: over w1 b1 w2 b2 w3 b3 obs_mean obs_std action_scale */
    const char *source_sha256; /* provenance: sha256 of the checkpoint file it was exported from */
    int weights;               /* FFM_WEIGHTS_FP32 (0, what a zeroed struct means) or FFM_WEIGHTS_INT8 */
    ffm_mlp_q8 q8;             /* FFM_WEIGHTS_INT8 only; the CRC then covers w1 b1 w2q w2_scale b2 w3 b3
                                * obs_mean obs_std action_scale */
    int action;                /* FFM_ACTION_TORQUE (0, what a zeroed struct means), FFM_ACTION_JOINT_RATE or
                                * FFM_ACTION_JOINT_RATE_RESIDUAL; the CRC of a joint-rate policy also covers it (4 bytes, little-endian, after the
                                * arrays), so a header cannot change its kind without failing its CRC */
} ffm_policy;

typedef struct {
    const ffm_policy *policy;
    uint32_t policy_faults;    /* result of ffm_runtime_init; non-zero -> every ffm_act gives the safe action */
    ffm_mlp_workspace ws;
    float action[FFM_MLP_MAX_OUT]; /* last normalized action in [-1, 1], for telemetry */
} ffm_runtime;

/* Checks shape against the contract, layout version and hash against the core's, and the weights' CRC.
 * Returns the fault bits (0 = fit to fly). Costs one pass over the weights: call it at start-up. */
uint32_t ffm_policy_check(const ffm_policy *p);
uint32_t ffm_policy_crc32(const ffm_policy *p);
uint32_t ffm_runtime_init(ffm_runtime *rt, const ffm_policy *p);

/* state -> torque[6] (Nm; for a FFM_ACTION_JOINT_RATE policy the joint-rate reference, rad/s). Returns fault
 * bits; on any fault the output is the safe action (all zero). */
uint32_t ffm_act(float *torque, ffm_runtime *rt, const ffm_state *state);
/* The same from a built observation vector obs[FFM_OBS_DIM] (ffm-act, parity tests). */
uint32_t ffm_act_obs(float *torque, ffm_runtime *rt, const float *obs);

/* The policy compiled in from an exported header (ffm_policy_compiled.c). */
const ffm_policy *ffm_policy_compiled(void);

#endif
