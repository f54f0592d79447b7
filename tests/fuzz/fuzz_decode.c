/* libFuzzer harness: decoding one LCM message type from arbitrary bytes (FUZZ_MSG picks the type).
 * A decode must never read out of bounds or crash; what decodes must re-encode to the same bytes. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_episode_event_t.h"
#include "ffm_joint_command_t.h"
#include "ffm_robot_state_t.h"
#include "ffm_runtime_event_t.h"
#include "ffm_runtime_health_t.h"

#define CAT(a, b) a##b
#define XCAT(a, b) CAT(a, b)
#define T XCAT(ffm_, FUZZ_MSG)
#define F(name) XCAT(T, _##name)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    T msg;
    int n, m;
    uint8_t *again;
    if (size > (1u << 20)) return 0;
    memset(&msg, 0, sizeof msg);
    n = F(decode)(data, 0, (int)size, &msg);
    if (n < 0) return 0;
    m = F(encoded_size)(&msg);
    if (m != n) abort();                       /* the decoder consumed what the encoder would write */
    again = malloc((size_t)m);
    if (!again) abort();
    if (F(encode)(again, 0, m, &msg) != m) abort();
    if (memcmp(again, data, (size_t)m) != 0) abort();
    free(again);
    F(decode_cleanup)(&msg);
    return 0;
}
