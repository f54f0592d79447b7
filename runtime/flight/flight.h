/* ffm-flight's parts and what they share: options, the flight (everything the loop owns), the LCM
 * adapter (flight_lcm.c) and the loop (flight_loop.c). main and the options are ffm_flight.c; the
 * controllers are controller*.c; the mode logic is flight_supervisor.c. */
#ifndef FLIGHT_H
#define FLIGHT_H

#include <stdint.h>

#include <lcm/lcm.h>

#include "controller.h"
#include "ffm_joint_command_t.h"
#include "ffm_robot_state_t.h"
#include "flight_supervisor.h"

typedef struct {
    int realtime;
    const flight_controller *controller;
    double rate_hz, health_hz;
    int stale_ticks;
    long episodes;
    const char *url;
    const char *state_channel, *command_channel;
    int rt_priority;
    double compute_budget_ms;      /* a fresh state's command published later than this after it arrived: a deadline miss */
    double watchdog_margin_ms;     /* real time: no fresh state within period + this -> a stale tick (the watchdog) */
    double obstacle_radius_m;      /* --obstacle-radius, for a controller that uses it; < 0: not given */
    const char *plan_path;         /* --plan FILE, for a controller that flies a plan; NULL: not given */
    int quiet;
} flight_options;

typedef struct {
    lcm_t *lcm;
    lcm_subscription_t *state_sub;
    void *episode_sub;             /* ffm_episode_event_t_subscription_t */
} flight_lcm;

/* Everything the loop owns: caller-owned, on main's stack; the LCM callbacks get a pointer to it. */
typedef struct {
    flight_options opt;
    flight_lcm io;
    flight_controller_storage ctl;  /* the controller's state */
    uint32_t controller_hash;       /* health's policy_hash: the policy's CRC-32 or the baseline's identity */
    int new_stream;                 /* a stream (re)started since the last valid state: the controller resets */
    flight_supervisor sup;
    ffm_robot_state_t newest;       /* newest accepted state, not yet acted on when have_fresh */
    int64_t newest_recv_ns;         /* CLOCK_MONOTONIC when it was received (decoded and adopted) */
    int have_fresh;
    int resend;                     /* lockstep: the simulator re-sent the state we answered */
    int64_t answered_seq;
    int32_t answered_episode;
    ffm_joint_command_t last_cmd;
    int have_cmd;
    int64_t decode_failures;
    int64_t episodes_ended;
    int64_t commands_published;
    int64_t publish_failures;
    double last_period_us;
    int64_t last_tick_ns;
} flight;

/* flight_lcm.c: the only file that talks LCM. */
int flight_lcm_open(flight *f);              /* 0, or -1 with a message on stderr */
void flight_lcm_close(flight *f);
int flight_lcm_fileno(const flight *f);
int flight_lcm_handle(flight *f);            /* one message, blocking; < 0 on error */
void flight_lcm_drain(flight *f);            /* every pending message, without blocking */
void flight_lcm_publish_command(flight *f, const ffm_joint_command_t *cmd);
void flight_lcm_publish_event(flight *f, const flight_transition *t, uint32_t faults, int64_t seq);
void flight_lcm_publish_health(flight *f);
void flight_lcm_on_state_bytes(flight *f, const void *bytes, size_t len);   /* decode, classify, keep */

/* flight_loop.c */
int64_t flight_mono_ns(void);
int64_t flight_wall_us(void);
void flight_run_tick(flight *f);
void flight_run_realtime(flight *f, int signal_fd);
void flight_run_lockstep(flight *f, int signal_fd);

#endif
