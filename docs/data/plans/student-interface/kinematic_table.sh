#!/bin/sh
# Session 20: the plan tracker's route through kinematic interfaces, on the 75 plans of training draws of seeds 0-74
# (docs/data/plans/train-r0.2), in-process, noise off, hand-over near-slow 0.2 m/30 deg/0.1 rad/s unless marked.
# "pos": a joint set-point POS_LEAD steps ahead on the plan (nearest-indexed; QD_WEIGHT 0: by angles alone), flown
# as qd_ref = K_POS offset through a plain H* rate loop; "goal": the offset to the plan's last joint state (or, with
# GOAL_LEAD, to a carrot that far ahead), flown at the braking-limited rate along it, through hold-avoid's dampers
# (GOAL_EXEC=damped) or not; "hybrid": hold-avoid, but joints 2-3 on their own braking profiles to the plan's last
# state (the light joints as hold-avoid's, or re-solved for its EE twist); "ha": hold-avoid in C alone, the baseline.
# About 6 minutes on one core.
# Output: kinematic-table.txt (one line per row).
set -eu
cd "$(dirname "$0")/../../../.."
export SCENARIOS=docs/data/plans/train-r0.2 PLANS=docs/data/plans/train-r0.2 MAX_SEED=74
S="${PY:-.venv/bin/python} docs/data/plans/student-interface/plan_student_study.py teacher --n 75"
H="NEAR=0.2,30 SLOW=0.1"
row() { printf '%s | ' "$1"; shift; env "$@" | tail -n 1; }
row "ha: hold-avoid in C, its own hand-over (0.2 m/30 deg)"      IFACE=ha $S --handover rate
row "torque: the time-free teacher (reference)"                 IFACE=torque WN=2,1,1,2,2,2 $H $S --handover near-slow
row "pos, lead 0, K_POS 2"                                      IFACE=pos POS_LEAD=0 $H $S --handover near-slow
row "pos, lead 20 (0.5 s), K_POS 2"                             IFACE=pos POS_LEAD=20 $H $S --handover near-slow
row "pos, lead 10, K_POS 2, by angles alone"                    IFACE=pos POS_LEAD=10 QD_WEIGHT=0 $H $S --handover near-slow
row "pos, lead 20, K_POS 2, by angles alone"                    IFACE=pos POS_LEAD=20 QD_WEIGHT=0 $H $S --handover near-slow
row "pos, lead 40, K_POS 2, by angles alone"                    IFACE=pos POS_LEAD=40 QD_WEIGHT=0 $H $S --handover near-slow
row "pos, lead 10, K_POS 4, by angles alone"                    IFACE=pos POS_LEAD=10 QD_WEIGHT=0 K_POS=4 $H $S --handover near-slow
row "goal: the plan's last state, brake 0.3, no dampers"        IFACE=goal POS_RANGE=3.14159 BRAKE=0.3 $H $S --handover near-slow
row "goal, brake 0.5, no dampers"                               IFACE=goal POS_RANGE=3.14159 BRAKE=0.5 $H $S --handover near-slow
row "goal, brake 0.8, no dampers"                               IFACE=goal POS_RANGE=3.14159 BRAKE=0.8 $H $S --handover near-slow
row "goal, brake 0.5, dampers"                                  IFACE=goal GOAL_EXEC=damped POS_RANGE=3.14159 BRAKE=0.5 $H $S --handover near-slow
row "goal, brake 0.8, dampers"                                  IFACE=goal GOAL_EXEC=damped POS_RANGE=3.14159 BRAKE=0.8 $H $S --handover near-slow
row "goal, brake 1.0, dampers"                                  IFACE=goal GOAL_EXEC=damped POS_RANGE=3.14159 BRAKE=1.0 $H $S --handover near-slow
row "goal, brake 0.5, dampers, each joint on its own profile"   IFACE=goal GOAL_EXEC=damped GOAL_SYNC=0 POS_RANGE=3.14159 BRAKE=0.5 $H $S --handover near-slow
row "goal, carrot 20 steps on the plan, brake 0.8, dampers"     IFACE=goal GOAL_EXEC=damped GOAL_LEAD=20 QD_WEIGHT=0 POS_RANGE=3.14159 BRAKE=0.8 $H $S --handover near-slow
row "goal, carrot 80 steps on the plan, brake 0.8, dampers"     IFACE=goal GOAL_EXEC=damped GOAL_LEAD=80 QD_WEIGHT=0 POS_RANGE=3.14159 BRAKE=0.8 $H $S --handover near-slow
row "hybrid: joints 2-3 on their own profiles to the plan's last state, brake 0.5, the rest hold-avoid's rates" IFACE=hybrid HYBRID_TWIST=0 POS_RANGE=3.14159 BRAKE=0.5 $S --handover rate
row "hybrid, brake 0.5, the light joints re-solved for hold-avoid's EE twist" IFACE=hybrid POS_RANGE=3.14159 BRAKE=0.5 $S --handover rate
row "hybrid, brake 0.8, the light joints re-solved for hold-avoid's EE twist" IFACE=hybrid POS_RANGE=3.14159 BRAKE=0.8 $S --handover rate
row "hybrid, joints 2-3 on the plan's own time course (step-indexed, an oracle), the light joints re-solved" IFACE=hybrid HYBRID_TRACK=0 POS_RANGE=3.14159 $S --handover rate
row "hybrid, as above with the plan's rates 8 steps ahead"                                                   IFACE=hybrid HYBRID_TRACK=8 POS_RANGE=3.14159 $S --handover rate
