/* The hand-over from a reaching controller (the exported MLP) to hold-avoid, for ffm-flight --controller mlp-hold.
 *
 * A learned policy can bring the end effector near a target it was never trained on, yet not hold it to the strict
 * rule (0.05 m, 5 deg for 1 s): holding is local, precise control, which hold-avoid does (docs/baselines.md). The
 * plan controller hands over the same way once its plan ends. This is the rule, alone and testable:
 *
 *   REACH  the first phase of a stream. Each tick: d = |target_pos - ee_pos| and theta = the angle of the rotation
 *          from the EE's orientation to the target's (ffm_rotation_error), from the measured state. When
 *          d <= d_m and theta <= theta_rad: HOLD, from this tick on.
 *   HOLD   until the stream ends (sticky: no chattering between two controllers at the region's edge; hold-avoid
 *          holds from inside it, and a reach that left the region again would be the MLP's to fix, not a switch's).
 *
 * The defaults (0.1 m, 10 deg): twice the strict region, inside the paper's (0.2 m, 30 deg), so that hold-avoid
 * takes over with room to brake and the policy does the reaching. The input is the core-checked state
 * (ffm_baseline_check_input has passed: finite, unit quaternions); a non-finite error keeps the phase.
 * C99, libc/libm only, no heap, no mutable globals. */
#ifndef FFM_HANDOVER_H
#define FFM_HANDOVER_H

#include <stdint.h>

#include "ffm_baselines.h"

#define FFM_HANDOVER_D_M 0.1             /* m */
#define FFM_HANDOVER_THETA_RAD 0.17453292519943295   /* 10 deg */

/* mlp-rate's thresholds: the paper's capture region (0.2 m, 30 deg). A rate policy reaches that far; hold-avoid's own
 * final approach is better than its student's (measured on the 50 validation scenarios with the first rate student,
 * in-process: hand-over at 0.05 m / 5 deg 12 % strict, 0.1 m / 10 deg 36 %, 0.2 m / 30 deg 62 %, 0.3 m / 45 deg 64 %;
 * capture 78-82 % at each, no collision at any), so the student reaches and hold-avoid approaches and holds. */
#define FFM_HANDOVER_RATE_D_M 0.2
#define FFM_HANDOVER_RATE_THETA_RAD 0.52359877559829882   /* 30 deg */

enum { FFM_HANDOVER_REACH = 0, FFM_HANDOVER_HOLD = 1 };

typedef struct {
    double d_m;          /* m: hand over at a distance at most this ... */
    double theta_rad;    /* rad: ... and an orientation error at most this */
    int phase;           /* FFM_HANDOVER_REACH or _HOLD */
    int64_t handovers;   /* over the struct's life: REACH -> HOLD transitions (a report compares with what it printed) */
    double d;            /* m: the error of the last update (the hand-over's, once in HOLD) */
    double theta;        /* rad */
} ffm_handover;

/* Defaults, phase REACH. Returns 0 or FFM_FAULT_NULL_ARG. */
uint32_t ffm_handover_init(ffm_handover *h);
/* mlp-rate's: ffm_handover_init, then FFM_HANDOVER_RATE_D_M and _THETA_RAD (training/rate_loop.py calls this too). */
uint32_t ffm_handover_init_rate(ffm_handover *h);
/* Thresholds: d_m in (0, 1] m, theta_rad in (0, pi]; else FFM_FAULT_INPUT_RANGE and nothing changes. */
uint32_t ffm_handover_set(ffm_handover *h, double d_m, double theta_rad);
/* A new stream: REACH again. */
void ffm_handover_reset(ffm_handover *h);
size_t ffm_handover_size(void);   /* sizeof(ffm_handover), for ctypes */
/* One tick: the phase after this state (FFM_HANDOVER_REACH or _HOLD); -1 when h or in is NULL. */
int ffm_handover_update(ffm_handover *h, const ffm_baseline_input *in);

#endif
