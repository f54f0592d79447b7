/* Binds one exported policy header (chosen at build time with -DFFM_POLICY_HEADER="path") to the core.
 * The header's static const arrays live only in this translation unit. Either header format binds:
 * 1 (fp32, every layer) or 2 (int8 layer 2, ffm_mlp_q8.h); any other is refused at compile time. */
#include "ffm_policy.h"

#ifndef FFM_POLICY_HEADER
#error "build with -DFFM_POLICY_HEADER=\"path/to/policy.h\" (an exported header, see docs/checkpoint_format.md)"
#endif
#include FFM_POLICY_HEADER

#if !defined(FFM_POLICY_LAYOUT_VERSION) || FFM_POLICY_LAYOUT_VERSION != FFM_OBS_LAYOUT_VERSION
#error "policy header observation layout version differs from the core's FFM_OBS_LAYOUT_VERSION: re-export it"
#endif
#if FFM_POLICY_OBS_DIM != FFM_OBS_DIM_PP || FFM_POLICY_HIDDEN1 != FFM_HIDDEN1 || \
    FFM_POLICY_HIDDEN2 != FFM_HIDDEN2 || FFM_POLICY_ACT_DIM != FFM_ACT_DIM
#error "policy header dimensions differ from the core's 43-400-300-6"
#endif

#if !defined(FFM_POLICY_ACTION) || (FFM_POLICY_ACTION != FFM_ACTION_TORQUE && FFM_POLICY_ACTION != FFM_ACTION_JOINT_RATE && \
                                    FFM_POLICY_ACTION != FFM_ACTION_JOINT_RATE_RESIDUAL)
#error "policy header has no FFM_POLICY_ACTION 0 (torque), 1 (joint rate) or 2 (joint-rate residual): re-export it"
#endif

#if !defined(FFM_POLICY_HEADER_FORMAT)
#error "policy header has no FFM_POLICY_HEADER_FORMAT: not an exported header"
#elif FFM_POLICY_HEADER_FORMAT == 1
static const ffm_policy compiled = {
    {FFM_POLICY_OBS_DIM, FFM_POLICY_HIDDEN1, FFM_POLICY_HIDDEN2, FFM_POLICY_ACT_DIM,
     ffm_policy_obs_mean, ffm_policy_obs_std, ffm_policy_w1, ffm_policy_b1, ffm_policy_w2, ffm_policy_b2,
     ffm_policy_w3, ffm_policy_b3, ffm_policy_action_scale},
    FFM_POLICY_LAYOUT_VERSION,
    FFM_POLICY_LAYOUT_HASH,
    FFM_POLICY_CRC32,
    FFM_POLICY_SOURCE_SHA256,
    FFM_WEIGHTS_FP32,
    {0, NULL, NULL},
    FFM_POLICY_ACTION,
};
#elif FFM_POLICY_HEADER_FORMAT == 2
#if !defined(FFM_POLICY_Q8_VERSION) || FFM_POLICY_Q8_VERSION != FFM_MLP_Q8_VERSION
#error "int8 policy header version (FFM_POLICY_Q8_VERSION) differs from the core's FFM_MLP_Q8_VERSION: re-export it"
#endif
static const ffm_policy compiled = {
    {FFM_POLICY_OBS_DIM, FFM_POLICY_HIDDEN1, FFM_POLICY_HIDDEN2, FFM_POLICY_ACT_DIM,
     ffm_policy_obs_mean, ffm_policy_obs_std, ffm_policy_w1, ffm_policy_b1, NULL, ffm_policy_b2,
     ffm_policy_w3, ffm_policy_b3, ffm_policy_action_scale},
    FFM_POLICY_LAYOUT_VERSION,
    FFM_POLICY_LAYOUT_HASH,
    FFM_POLICY_CRC32,
    FFM_POLICY_SOURCE_SHA256,
    FFM_WEIGHTS_INT8,
    {FFM_POLICY_Q8_VERSION, ffm_policy_w2q, ffm_policy_w2_scale},
    FFM_POLICY_ACTION,
};
#else
#error "policy header format (FFM_POLICY_HEADER_FORMAT) is neither 1 (fp32) nor 2 (int8): not for this core"
#endif

const ffm_policy *ffm_policy_compiled(void) { return &compiled; }
