/* The flight runtime's input path, from datagram bytes to the core's state: decode, then copy field by
 * field. Shared by ffm-flight and the fuzz harnesses, so the fuzzer exercises exactly what flies. */
#ifndef FLIGHT_INPUT_H
#define FLIGHT_INPUT_H

#include <stddef.h>

#include "ffm_obs.h"
#include "ffm_robot_state_t.h"

/* 0 on success, -1 when the bytes are not a robot_state_t (wrong fingerprint, short, garbled). */
int flight_decode_state(ffm_robot_state_t *out, const void *bytes, size_t len);
void flight_state_to_core(ffm_state *out, const ffm_robot_state_t *msg);

#endif
