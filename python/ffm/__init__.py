"""ffm: learned path planning for a free-floating space manipulator.

One installed package (editable: `make deps`) over the tree's Python rooms:

    ffm.sim            the simulator's C ABI (sim_ode/ffsim.h) through ctypes     sim_ode/python/
    ffm.sim.studies    convergence, reachability, simulator bench                 sim_ode/studies/
    ffm.obs            the runtime core's observation builder through its C ABI    python/ffm/obs.py
    ffm.lcmtypes       the generated LCM message classes (lcmtypes/*.lcm)          python/ffm/lcmtypes.py
    ffm.training       environment, reward, DDPG/TD3, imitation, evaluation       training/
    ffm.export         checkpoint -> C header                                     export/
    ffm.logtools       flight logs: summary, export, plots                        logtools/
    ffm.flight         the flight launcher, fault proxy, flight benches           python/ffm/flight/
    ffm.fileio         the one atomic, checked file writer                        python/ffm/fileio.py
"""
from pathlib import Path

# The source tree this package is installed from (editable install): build products live under it.
REPO = Path(__file__).resolve().parents[2]
