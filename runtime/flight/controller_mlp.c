/* Controller mlp: the compiled-in exported policy, through the core (ffm_policy.h). */
#include "controller.h"

#include <stdio.h>

#include "ffm_policy.h"

FLIGHT_STATIC_ASSERT(sizeof(ffm_runtime) <= sizeof(flight_controller_storage), mlp_state_fits);
FLIGHT_STATIC_ASSERT(FFM_ACT_DIM == FLIGHT_TORQUE_DIM, mlp_torque_dim);

static uint32_t mlp_init(flight_controller_storage *st, uint32_t *identity)
{
    ffm_runtime *rt = (ffm_runtime *)(void *)st->bytes;
    uint32_t faults = ffm_runtime_init(rt, ffm_policy_compiled());
    if (faults == 0 && rt->policy->action != FFM_ACTION_TORQUE) faults = FFM_FAULT_POLICY_SHAPE;   /* rad/s, not Nm */
    *identity = faults == 0 ? rt->policy->crc32 : 0;
    return faults;
}

static void mlp_reset(flight_controller_storage *st)
{
    (void)st;   /* a feed-forward network keeps no episode memory */
}

static uint32_t mlp_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    ffm_runtime *rt = (ffm_runtime *)(void *)st->bytes;
    float u[FFM_ACT_DIM];
    uint32_t faults = ffm_act(u, rt, in->state);   /* its own guards again: the core's contract, whole */
    int k;
    for (k = 0; k < FFM_ACT_DIM; k++) torque[k] = (double)u[k];
    return faults;
}

static void mlp_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const ffm_runtime *rt = (const ffm_runtime *)(const void *)st->bytes;
    snprintf(out, cap, "mlp, policy crc32 0x%08lx (%d-%d-%d-%d)", (unsigned long)identity, rt->policy->mlp.n_in,
             rt->policy->mlp.n_h1, rt->policy->mlp.n_h2, rt->policy->mlp.n_out);
}

const flight_controller flight_controller_mlp = {
    "mlp",
    "                              mlp            the compiled-in policy (exported MLP)\n",
    mlp_init, mlp_reset, mlp_act, NULL, mlp_describe, NULL, NULL,
};
