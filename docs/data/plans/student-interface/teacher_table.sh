#!/bin/sh
# The teacher rows of docs/time_optimal.md "Which interface a plan student can learn": the plan tracker's law flown
# through each interface on the 75 plans of training draws session 16 committed (seeds 0-74 of docs/data/plans/train-r0.2), in-process,
# noise off unless marked. About 3 minutes on one core. Output: teacher-table.txt (one line per row).
set -eu
cd "$(dirname "$0")/../../../.."
export SCENARIOS=docs/data/plans/train-r0.2 PLANS=docs/data/plans/train-r0.2 MAX_SEED=74
S="${PY:-.venv/bin/python} docs/data/plans/student-interface/plan_student_study.py teacher --n 75"
row() { printf '%s | ' "$1"; shift; env "$@" | tail -n 1; }
row "torque, hand-over rate (0.2 m/30 deg, moving)"          IFACE=torque $S --handover rate
row "torque, hand-over near (0.06 m/6 deg, moving)"          IFACE=torque $S --handover near
row "torque, near-slow 0.06/6/0.05"                          IFACE=torque $S --handover near-slow
row "torque, near-slow 0.2/30/0.1"                           IFACE=torque NEAR=0.2,30 SLOW=0.1 $S --handover near-slow
row "torque, near-slow 0.2/30/0.1, time-indexed"             IFACE=torque NEAR=0.2,30 SLOW=0.1 $S --handover near-slow --indexed
row "torque, near-slow 0.2/30/0.1, sensor noise"             IFACE=torque NEAR=0.2,30 SLOW=0.1 $S --handover near-slow --noise 1
row "torque, near-slow 0.2/30/0.1, flight substep"           IFACE=torque NEAR=0.2,30 SLOW=0.1 $S --handover near-slow --substep 2.5e-5
row "torque, near-slow 0.2/30/0.1, wn 2,1,1,2,2,2"           IFACE=torque NEAR=0.2,30 SLOW=0.1 WN=2,1,1,2,2,2 $S --handover near-slow
row "accel (3 x p99), near-slow"                             IFACE=accel SCALE_MARGIN=3 $S --handover near-slow
row "accel (1.25 x p99: labels clipped), near-slow"          IFACE=accel $S --handover near-slow
row "rate-plain, near-slow"                                  IFACE=rate-plain $S --handover near-slow
row "rate-vec, near-slow"                                    IFACE=rate-vec $S --handover near-slow
row "rate (hold-avoid's execution, dampers), near-slow"      IFACE=rate $S --handover near-slow
row "sens: rate-plain, white 1e-3"                           IFACE=rate-plain $S --handover near-slow --action-noise 0.001
row "sens: rate-plain, white 3e-3"                           IFACE=rate-plain $S --handover near-slow --action-noise 0.003
row "sens: rate-plain, white 1e-2"                           IFACE=rate-plain $S --handover near-slow --action-noise 0.01
row "sens: accel (3 x p99), white 1e-2"                      IFACE=accel SCALE_MARGIN=3 $S --handover near-slow --action-noise 0.01
row "sens: torque, white 1e-2"                               IFACE=torque $S --handover near-slow --action-noise 0.01
row "sens: torque, white 3e-2"                               IFACE=torque $S --handover near-slow --action-noise 0.03
row "sens: torque, white 1e-1"                               IFACE=torque $S --handover near-slow --action-noise 0.1
row "sens: torque, bias 1e-2"                                IFACE=torque BIAS=0.01 $S --handover near-slow
row "sens: torque, bias 3e-2"                                IFACE=torque BIAS=0.03 $S --handover near-slow
row "sens: torque wn 2,1,1,2,2,2, white 3e-2"                IFACE=torque WN=2,1,1,2,2,2 $S --handover near-slow --action-noise 0.03
row "sens: torque wn 2,1,1,2,2,2, white 1e-1"                IFACE=torque WN=2,1,1,2,2,2 $S --handover near-slow --action-noise 0.1
row "sens: torque wn 2,1,1,2,2,2, bias 3e-2"                 IFACE=torque WN=2,1,1,2,2,2 BIAS=0.03 $S --handover near-slow
row "sens: torque wn 2,1,1,2,2,2, bias 3e-2, 0.2/30/0.1"     IFACE=torque WN=2,1,1,2,2,2 BIAS=0.03 NEAR=0.2,30 SLOW=0.1 $S --handover near-slow
