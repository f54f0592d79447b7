/* libFuzzer harness: the flight runtime's whole input path. Bytes -> robot_state_t decode -> the core's
 * state -> guards -> observation -> forward pass -> torque. Whatever the bytes, the torque is finite and
 * within its bound, and a fault always comes with the safe action. Inputs that do not decode are also
 * taken as raw doubles of the core's state, so the guards see every bit pattern. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_policy.h"
#include "flight_input.h"

static const double bound[FFM_ACT_DIM] = {6, 6, 6, 3, 3, 3};

static void check(const ffm_state *s, ffm_runtime *r)
{
    float torque[FFM_ACT_DIM];
    uint32_t faults = ffm_act(torque, r, s);
    int k;
    for (k = 0; k < FFM_ACT_DIM; k++) {
        if (!isfinite(torque[k]) || fabs((double)torque[k]) > bound[k]) abort();
        if (faults != 0 && torque[k] != 0.0f) abort();
    }
}

/* The harness's one runtime: initialised once (the start-up CRC over 560 kB of weights would otherwise
 * dominate every execution). ffm_act keeps no state between calls but its workspace. */
static ffm_runtime rt;

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc; (void)argv;
    if (ffm_runtime_init(&rt, ffm_policy_compiled()) != 0) abort();
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    ffm_robot_state_t msg;
    ffm_state s;
    if (flight_decode_state(&msg, data, size) == 0) {
        flight_state_to_core(&s, &msg);
        check(&s, &rt);
    }
    if (size >= sizeof s) {
        memcpy(&s, data, sizeof s);
        check(&s, &rt);
    }
    return 0;
}
