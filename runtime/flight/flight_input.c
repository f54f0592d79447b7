#include "flight_input.h"

#include <limits.h>
#include <string.h>

#include "ffm_robot_state_t_fields.h"   /* generated from lcmtypes/robot_state_t.lcm (lcmtypes/gen_fields.py) */
#include "flight_assert.h"

/* The message's field counts, from its one definition. */
enum {
#define FLIGHT_X(type, name, n) FLIGHT_RS_N_##name = (n),
    FFM_ROBOT_STATE_T_FIELDS(FLIGHT_X)
#undef FLIGHT_X
    FLIGHT_RS_N_end_
};

/* Every field of the core's state (FFM_STATE_FIELDS, its one list) is a double field of the message with as
 * many components, and the list covers all of ffm_state: the copy below cannot drift from either side. */
#define FLIGHT_X(name, n, lo, hi, q) \
    FLIGHT_STATIC_ASSERT(FLIGHT_RS_N_##name == (n) && sizeof(((ffm_robot_state_t *)0)->name) == (n) * sizeof(double), core_##name);
FFM_STATE_FIELDS(FLIGHT_X)
#undef FLIGHT_X
#define FLIGHT_X(name, n, lo, hi, q) + (n)   /* NOLINT(bugprone-macro-parentheses): a term of a sum */
FLIGHT_STATIC_ASSERT(sizeof(ffm_state) == (0 FFM_STATE_FIELDS(FLIGHT_X)) * sizeof(double), core_state_is_its_fields);
#undef FLIGHT_X

int flight_decode_state(ffm_robot_state_t *out, const void *bytes, size_t len)
{
    if (out == NULL || bytes == NULL || len > INT_MAX) return -1;
    /* robot_state_t has no variable-length fields: a decode allocates nothing, no cleanup needed */
    return ffm_robot_state_t_decode(bytes, 0, (int)len, out) < 0 ? -1 : 0;
}

void flight_state_to_core(ffm_state *s, const ffm_robot_state_t *m)
{
#define FLIGHT_X(name, n, lo, hi, q) memcpy(s->name, m->name, sizeof s->name);
    FFM_STATE_FIELDS(FLIGHT_X)
#undef FLIGHT_X
}
