/* In-process rollout of the compiled-in policy on the simulator: the same code path as the LCM flight
 * loop (ffsim_get_measured -> ffm_state -> ffm_act -> ffsim_step), without LCM. The end-to-end test
 * compares a lockstep flight's log against this, state by state. A joint-rate policy (FFM_POLICY_ACTION 1, or 2: a
 * residual on hold-avoid's task rates) is flown as ffm-flight's default controller for it, mlp-rate, flies it
 * (runtime/flight/controller_mlp_rate.c): the hand-over at the paper's region, hold-avoid after it, the rates (plus
 * ffm_hold_avoid_rates for a residual) through ffm_hold_avoid_execute before.
 *   inproc_rollout [--seed N] [--noise 0|1] [--steps N] > states.csv
 * One row per state: seq, joint_pos[6], joint_vel[6], ee_pos[3], applied_torque[6] (%.17g). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_baselines.h"
#include "ffm_handover.h"
#include "ffm_policy.h"
#include "ffsim.h"

/* mlp-rate's act on a state that passed the core's guard (controller_mlp_rate.c, in the same order) */
static uint32_t rate_act(double u[FFSIM_NUM_JOINTS], ffm_runtime *rt, ffm_baseline *hold, ffm_handover *ho,
                         const ffsim_state *m, const ffm_state *s)
{
    ffm_baseline_input bin, checked;
    double qd_ref[FFM_ACT_DIM], qd_prior[FFM_ACT_DIM] = {0.0};
    float a[FFM_ACT_DIM];
    uint32_t faults;
    int k;
    memcpy(bin.base_pos, m->base_pos, sizeof bin.base_pos);
    memcpy(bin.base_quat, m->base_quat, sizeof bin.base_quat);
    memcpy(bin.joint_pos, m->joint_pos, sizeof bin.joint_pos);
    memcpy(bin.joint_vel, m->joint_vel, sizeof bin.joint_vel);
    memcpy(bin.ee_pos, m->ee_pos, sizeof bin.ee_pos);
    memcpy(bin.ee_quat, m->ee_quat, sizeof bin.ee_quat);
    memcpy(bin.target_pos, m->target_pos, sizeof bin.target_pos);
    memcpy(bin.target_quat, m->target_quat, sizeof bin.target_quat);
    memcpy(bin.obstacle_pos, m->obstacle_pos, sizeof bin.obstacle_pos);
    faults = ffm_baseline_check_input(&checked, &bin);
    if (faults == 0 && ffm_handover_update(ho, &checked) == FFM_HANDOVER_HOLD) return ffm_baseline_act(u, hold, &bin);
    for (k = 0; k < FFSIM_NUM_JOINTS; k++) u[k] = 0.0;
    if (faults != 0) return faults;
    faults = ffm_act(a, rt, s);
    if (faults != 0) return faults;
    if (rt->policy->action == FFM_ACTION_JOINT_RATE_RESIDUAL) {
        faults = ffm_hold_avoid_rates(qd_prior, hold, &bin);
        if (faults != 0) return faults;
    }
    for (k = 0; k < FFM_ACT_DIM; k++) qd_ref[k] = qd_prior[k] + (double)a[k];
    return ffm_hold_avoid_execute(u, hold, &bin, qd_ref);
}

int main(int argc, char **argv)
{
    unsigned long long seed = 0;
    int noise = 0, steps = 400, i, k;
    ffsim_config cfg;
    ffsim_scenario sc;
    ffsim_state m;
    ffm_runtime rt;
    ffm_baseline hold;
    ffm_handover ho;
    int rate;
    char err[512];
    ffsim *sim;
    for (i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--seed")) seed = strtoull(argv[i + 1], NULL, 10);
        else if (!strcmp(argv[i], "--noise")) noise = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--steps")) steps = atoi(argv[i + 1]);
        else { fprintf(stderr, "inproc_rollout: unknown option %s\n", argv[i]); return 2; }
    }
    if (ffm_runtime_init(&rt, ffm_policy_compiled()) != 0) { fprintf(stderr, "inproc_rollout: policy fails its checks\n"); return 3; }
    rate = rt.policy->action != FFM_ACTION_TORQUE;
    if (ffm_baseline_init(&hold, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf()) != 0 || ffm_handover_init_rate(&ho) != 0) {
        fprintf(stderr, "inproc_rollout: hold-avoid or the hand-over fails its checks\n");
        return 3;
    }
    ffsim_default_config(&cfg);
    cfg.noise_on = noise;
    sim = ffsim_create(NULL, &cfg, err, sizeof err);
    if (!sim) { fprintf(stderr, "inproc_rollout: %s\n", err); return 2; }
    ffsim_default_scenario(&sc);
    if (ffsim_reset(sim, &sc, seed) != 0) { fprintf(stderr, "inproc_rollout: %s\n", ffsim_last_error(sim)); return 2; }
    for (i = 0; i <= steps; i++) {
        ffm_state s;
        float torque[FFM_ACT_DIM];
        double u[FFSIM_NUM_JOINTS];
        uint32_t faults;
        ffsim_get_measured(sim, &m);
        printf("%d", i);
        for (k = 0; k < 6; k++) printf(",%.17g", m.joint_pos[k]);
        for (k = 0; k < 6; k++) printf(",%.17g", m.joint_vel[k]);
        for (k = 0; k < 3; k++) printf(",%.17g", m.ee_pos[k]);
        for (k = 0; k < 6; k++) printf(",%.17g", m.applied_torque[k]);
        printf("\n");
        if (i == steps) break;
        memcpy(s.joint_pos, m.joint_pos, sizeof s.joint_pos);
        memcpy(s.joint_vel, m.joint_vel, sizeof s.joint_vel);
        memcpy(s.ee_pos, m.ee_pos, sizeof s.ee_pos);
        memcpy(s.ee_quat, m.ee_quat, sizeof s.ee_quat);
        memcpy(s.ee_lin_vel, m.ee_lin_vel, sizeof s.ee_lin_vel);
        memcpy(s.ee_ang_vel, m.ee_ang_vel, sizeof s.ee_ang_vel);
        memcpy(s.target_pos, m.target_pos, sizeof s.target_pos);
        memcpy(s.target_quat, m.target_quat, sizeof s.target_quat);
        memcpy(s.target_lin_vel, m.target_lin_vel, sizeof s.target_lin_vel);
        memcpy(s.target_ang_vel, m.target_ang_vel, sizeof s.target_ang_vel);
        memcpy(s.obstacle_pos, m.obstacle_pos, sizeof s.obstacle_pos);
        faults = ffm_act(torque, &rt, &s);   /* on a fault the core gives zero torque, as the flight loop does */
        for (k = 0; k < FFSIM_NUM_JOINTS; k++) u[k] = (double)torque[k];
        if (rate && faults == 0) (void)rate_act(u, &rt, &hold, &ho, &m, &s);   /* the loop acts on guarded states only */
        if (ffsim_step(sim, u) != 0) { fprintf(stderr, "inproc_rollout: %s\n", ffsim_last_error(sim)); return 2; }
    }
    ffsim_destroy(sim);
    return 0;
}
