#!/usr/bin/env python3
"""Peer timing for the muscle benchmark: OpenSim 4.6 Thelen2003Muscle (arm26 BIClong) static
equilibrium (Muscle.computeEquilibrium) plus the tendon force, through the Python bindings,
over 1000 elbow angles and activations. Prints evaluations per second.
"""
import math
import os
import time

import opensim as osim

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
model = osim.Model(os.path.join(ROOT, "data", "arm26", "arm26.osim"))
state = model.initSystem()
elbow = model.getCoordinateSet().get("r_elbow_flex")
muscle = model.getMuscles().get("BIClong")
n = 1000
start = time.perf_counter()
total = 0.0
for i in range(n):
    x = i / n
    elbow.setValue(state, 2.2 * abs(math.sin(7 * x)))
    muscle.setActivation(state, 0.05 + 0.9 * x)
    model.realizeVelocity(state)
    muscle.computeEquilibrium(state)
    model.realizeDynamics(state)
    total += muscle.getTendonForce(state)
elapsed = time.perf_counter() - start
print(f"opensim_equilibrium_evaluations_per_second {n / elapsed:.4e}")
