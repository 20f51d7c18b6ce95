#!/usr/bin/env python3
"""Write configs/subjects/vilimek_elbow.toml: the seed's seven-muscle elbow (Vilimek 2007).

Six muscles take arm26's parameters and a polynomial path fitted to the muscle-tendon lengths
and elbow moment arms that OpenSim 4.6 computes for arm26 over the elbow's range (shoulder at
0 rad). Lengths and moment arms are fitted together (moment arm = -dl/dq), degree 5 in the
elbow angle. Brachioradialis is not in arm26: its parameters are literature values (Holzbaur,
Murray & Delp 2005 upper-extremity model) and its path is built from a moment-arm curve
rising from 2.5 cm at full extension to 7.5 cm at 100 deg of flexion (magnitudes as measured by
Murray, Delp & Buchanan 1995), with the length at 90 deg equal to l_opt + l_TS.
Run from the repository root: python3 scripts/fit_vilimek_elbow.py   (needs opensim, numpy)
"""
import math
import os

import numpy as np
import opensim as osim

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEGREE = 5

model = osim.Model(os.path.join(ROOT, "data", "arm26", "arm26.osim"))
state = model.initSystem()
shoulder = model.getCoordinateSet().get("r_shoulder_elev")
elbow = model.getCoordinateSet().get("r_elbow_flex")
angles = np.linspace(0.0, 2.3, 93)
samples = {}
for name in ("BIClong", "BICshort", "BRA", "TRIlong", "TRIlat", "TRImed"):
    muscle = model.getMuscles().get(name)
    lengths, arms = [], []
    for q in angles:
        shoulder.setValue(state, 0.0)
        elbow.setValue(state, float(q))
        model.realizePosition(state)
        lengths.append(muscle.getLength(state))
        arms.append(muscle.computeMomentArm(state, elbow))
    samples[name] = (muscle, np.array(lengths), np.array(arms))


def fit(lengths, arms):
    # Rows: l(q) = sum c_k q^k and r(q) = -sum k c_k q^(k-1), weighted so both count alike.
    weight = np.std(lengths) / max(np.std(arms), 1e-9)
    a_len = np.vander(angles, DEGREE + 1, increasing=True)
    a_arm = np.zeros_like(a_len)
    for k in range(1, DEGREE + 1):
        a_arm[:, k] = -k * angles ** (k - 1)
    a = np.vstack([a_len, weight * a_arm])
    b = np.concatenate([lengths, weight * arms])
    c, *_ = np.linalg.lstsq(a, b, rcond=None)
    fit_len = a_len @ c
    fit_arm = a_arm @ c
    return c, np.abs(fit_len - lengths).max(), np.abs(fit_arm - arms).max()


lines = [
    "# The seed's seven-muscle elbow (Vilimek 2007), written by scripts/fit_vilimek_elbow.py.",
    "# Six muscles: arm26's parameters (OpenSim 4.6) and polynomial paths fitted to arm26's lengths and",
    "# elbow moment arms over 0-2.3 rad (shoulder at 0). Brachioradialis: Holzbaur et al. 2005",
    "# parameters and a moment-arm curve of the magnitudes of Murray et al. 1995 (see the script).",
    "# Curves: the seed's (family vilimek), rigid tendon, constant pennation angle (the seed's eq. 5).",
    "# Activation: the seed's eq. 7 with tau_rise = 0.02 s, tau_fall = 0.06 s (ours: the paper gives none).",
    "# Channels as in the seed: BIClong's EMG drives BIClong, BICshort and BRA; TRImed takes the mean",
    "# of TRIlong and TRIlat.",
    'name = "vilimek_elbow"',
    'dofs = ["r_elbow_flex"]',
    "",
    "[defaults]",
    'family = "vilimek"',
    'tendon = "rigid"',
    'pennation = "constant_angle"',
    "max_contraction_velocity = 10.0",
    "",
    "[defaults.activation]",
    'model = "vilimek"',
    "rise_time_constant_s = 0.02",
    "fall_time_constant_s = 0.06",
]
channels = {
    "BIClong": ["BIClong"], "BICshort": ["BIClong"], "BRA": ["BIClong"],
    "TRIlong": ["TRIlong"], "TRIlat": ["TRIlat"], "TRImed": ["TRIlong", "TRIlat"],
}


def muscle_block(name, f_max, l_opt, l_ts, penn, coeffs, note, chans):
    terms = ", ".join(f"[{float(c)!r}, {k}]" for k, c in enumerate(coeffs))
    return [
        "",
        "[[muscle]]",
        f'name = "{name}"',
        f'note = "{note}"',
        f"max_isometric_force = {float(f_max)!r}",
        f"optimal_fiber_length = {float(l_opt)!r}",
        f"tendon_slack_length = {float(l_ts)!r}",
        f"pennation_angle_at_optimal = {float(penn)!r}",
        "channels = [" + ", ".join(f'"{c}"' for c in chans) + "]",
        "",
        "[muscle.path]",
        'coordinates = ["r_elbow_flex"]',
        f"terms = [{terms}]",
    ]


for name, (muscle, lengths, arms) in samples.items():
    c, err_len, err_arm = fit(lengths, arms)
    note = f"arm26; path fit max error {err_len * 1000:.3f} mm length, {err_arm * 1000:.3f} mm moment arm"
    print(name, note)
    lines += muscle_block(name, muscle.getMaxIsometricForce(), muscle.getOptimalFiberLength(),
                          muscle.getTendonSlackLength(), muscle.getPennationAngleAtOptimalFiberLength(),
                          c, note, channels[name])

# Brachioradialis: moment arm r(q) = 0.075 - (0.05 / q_peak^2) (q - q_peak)^2, q_peak = 100 deg;
# l(q) = l(pi/2) - integral of r from pi/2 to q.
q_peak = math.radians(100.0)
k = 0.05 / q_peak ** 2
l_opt, l_ts = 0.1726, 0.1332
# r = (0.075 - k q_peak^2) + 2 k q_peak q - k q^2  =>  l = C - [r0 q + k q_peak q^2 - k q^3 / 3]
r0 = 0.075 - k * q_peak ** 2
integral = lambda q: r0 * q + k * q_peak * q ** 2 - k * q ** 3 / 3
constant = l_opt + l_ts + integral(math.pi / 2)
brd = [constant, -r0, -k * q_peak, k / 3]
lines += muscle_block("BRD", 261.33, l_opt, l_ts, 0.0, brd,
                      "brachioradialis: Holzbaur et al. 2005 parameters; literature moment-arm curve (not arm26)", ["BRD"])
path = os.path.join(ROOT, "configs", "subjects", "vilimek_elbow.toml")
open(path, "w").write("\n".join(lines) + "\n")
print("wrote", path)
