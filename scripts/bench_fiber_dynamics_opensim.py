"""OpenSim 4.6's forward simulation of one muscle with fibre dynamics, timed (docs/PERFORMANCE.md,
'Fibre dynamics'): gait2392's soleus as Millard2012EquilibriumMuscle (damped) and as
Thelen2003Muscle, its walk36 length (19.5-21.5 s) prescribed and its EMG as excitation, as
tests/fixtures/make_fiber_dynamics_fixture.py builds it; one integration over the 2 s at
accuracy 1e-9 (the fixture's) and 1e-6, model building and initialisation included, reported as
100 Hz frames per second of wall time. (The Thelen case keeps the fixture's 0.01 ms activation
time constants, which make it stiff: an upper bound on OpenSim's time for it.)
Run: python3 scripts/bench_fiber_dynamics_opensim.py   (pip install opensim==4.6)
"""
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "fixtures"))
import numpy as np
import opensim as osim

import make_fiber_dynamics_fixture as fixture  # noqa: E402  (builds its fixture on import)


def timed(kind, accuracy):
    gait = os.path.join(HERE, "..", "data", "gait_lowerlimb")
    model = osim.Model(os.path.join(gait, "gait2392.osim"))
    soleus = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get("soleus_r"))
    params = dict(max_isometric_force=soleus.getMaxIsometricForce(),
                  optimal_fiber_length=soleus.getOptimalFiberLength(),
                  tendon_slack_length=soleus.getTendonSlackLength(),
                  pennation_angle_at_optimal=soleus.getPennationAngleAtOptimalFiberLength(),
                  max_contraction_velocity=soleus.getMaxContractionVelocity(),
                  FmaxTendonStrain=soleus.get_FmaxTendonStrain())
    start = time.perf_counter()
    fixture.simulate(kind, params, fixture.length, fixture.excitation, 0.0, 2.0, accuracy=accuracy,
                     sample=False)
    return time.perf_counter() - start


for kind in ["millard_damped", "thelen"]:
    for accuracy in [1e-9, 1e-6]:
        seconds = timed(kind, accuracy)
        print(f"OpenSim 4.6 {kind}, accuracy {accuracy:g}: {seconds:.3f} s for 2 s, {200 / seconds:,.0f} frames/s at 100 Hz")
