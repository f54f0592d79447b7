/* Smallest image that keeps every core path alive for the Cortex-M7 size report (make cross). */
#include "ffm_policy.h"

static ffm_runtime rt;  /* caller-owned runtime: .bss */
static ffm_state state; /* would be filled by the flight adapter */
static float torque[FFM_ACT_DIM];

int main(void)
{
    if (ffm_runtime_init(&rt, ffm_policy_compiled()) != 0) return 1;
    state.ee_quat[0] = 1.0;
    state.target_quat[0] = 1.0;
    return (int)ffm_act(torque, &rt, &state);
}
