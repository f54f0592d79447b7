/* The one controller interface of the flight loop. Whoever flies (the exported MLP, pd-ik, resolved-rate, hold-avoid, plan,
 * mlp-hold, mlp-rate)
 * is a flight_controller: the loop calls init once, reset when a new stream (episode or restarted
 * simulator) gives its first valid state, and act on every fresh state that passed the core's guard on
 * the whole state (ffm_obs_build: a corrupt message is corrupt even in a field this controller does not
 * read, and safe mode must not depend on who flies). act returns fault bits (FFM_FAULT_*); non-zero means
 * the torque is zero and the tick is safe.
 *
 * Adding a controller: one file controller_<name>.c defining a const flight_controller, and one entry in
 * the table of controller.c. Its state lives in the loop's flight_controller_storage (no heap, no globals);
 * the file checks at compile time that it fits. */
#ifndef FLIGHT_CONTROLLER_H
#define FLIGHT_CONTROLLER_H

#include <stddef.h>
#include <stdint.h>

#include "ffm_obs.h"
#include "flight_assert.h"
#include "ffm_robot_state_t.h"

#define FLIGHT_TORQUE_DIM 6
/* bytes; each controller static-asserts its state fits. 64 KiB for plan: its plan (57,728 B of doubles) and tracker */
#define FLIGHT_CONTROLLER_STORAGE 65536

typedef union {                   /* caller-owned, suitably aligned storage for one controller's state */
    unsigned char bytes[FLIGHT_CONTROLLER_STORAGE];
    double align_double;
    int64_t align_int64;
    void *align_pointer;
} flight_controller_storage;


typedef struct {                  /* what act sees: the same for every controller */
    const ffm_robot_state_t *msg; /* the accepted state as received */
    const ffm_state *state;       /* its core view (flight_state_to_core) */
    const float *obs;             /* the guarded observation (FFM_OBS_DIM floats) */
} flight_controller_input;

typedef struct {
    const char *name;             /* --controller NAME; the start event names it */
    const char *help;             /* its lines in --help (each indented 30 columns, ends in \n) */
    /* start-up checks; 0 when ready to fly. *identity: health's policy_hash (a CRC-32 of what flies). */
    uint32_t (*init)(flight_controller_storage *st, uint32_t *identity);
    void (*reset)(flight_controller_storage *st);   /* a new stream: before act on its first valid state */
    uint32_t (*act)(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in);
    /* optional (NULL): after act, a line for humans (pd-ik: its goal, once per episode) */
    void (*report)(flight_controller_storage *st, const ffm_robot_state_t *msg, int quiet);
    /* the summary's controller line */
    void (*describe)(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap);
    /* optional (NULL: it does not use one): the obstacle radius in m, a mission parameter (--obstacle-radius;
     * the bus carries the obstacle's centre only), after init; rewrites *identity; 0 when taken */
    uint32_t (*set_obstacle_radius)(flight_controller_storage *st, double radius_m, uint32_t *identity);
    /* optional (NULL: it flies no plan; non-NULL: it needs one, and refuses to start without): the plan file's
     * text (--plan FILE), after init, copied into st; rewrites *identity. 0 when taken, else fault bits and one
     * line in err naming the line and field of the file (ffm_plan_parse's message) */
    uint32_t (*set_plan)(flight_controller_storage *st, const char *text, size_t len, char *err, size_t err_cap,
                         uint32_t *identity);
} flight_controller;

extern const flight_controller flight_controller_mlp;
extern const flight_controller flight_controller_pd_ik;
extern const flight_controller flight_controller_resolved_rate;
extern const flight_controller flight_controller_hold_avoid;
extern const flight_controller flight_controller_plan;
extern const flight_controller flight_controller_mlp_hold;
extern const flight_controller flight_controller_mlp_rate;

const flight_controller *flight_controller_find(const char *name);   /* NULL when unknown */
int flight_controller_count(void);
const flight_controller *flight_controller_at(int i);                  /* NULL when out of range */

#endif
