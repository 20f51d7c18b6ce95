"""The gait benchmark's table from Python (docs/python.md, docs/VALIDATION.md).

Calibrates configs/gait_lowerlimb.toml on walk36 19–29 s and run81 0–20 s with rigid,
quasi-static and dynamic elastic tendons, runs the uncalibrated subject and CEINMS-RT's own
calibrated subject, and prints R² per trial and dof — the rows `bash scripts/gait_benchmark.sh`
writes. With matplotlib installed it also saves walk45's ankle moment.

    pip install ./python matplotlib && python python/examples/gait_benchmark.py
"""
import copy
import pathlib
import tempfile
import tomllib

import pandas as pd

import myodyn

root = pathlib.Path(__file__).resolve().parents[2]
configs = root / "configs"
base = tomllib.loads((configs / "gait_lowerlimb.toml").read_text())

# CEINMS-RT's calibrated subject, with CEINMS's model choices and its calibration's delay.
ceinms = myodyn.Subject.from_ceinms(root / "data/gait_lowerlimb/subject_calibrated.xml", delay_s=0.1)
ceinms_file = pathlib.Path(tempfile.mkdtemp()) / "ceinms_subject.toml"
ceinms_file.write_text(ceinms.to_toml())

rows = []
results = {}
for label, tendon, calibrated, subject in [
    ("myodyn calibrated", "rigid", True, None),
    ("myodyn calibrated, quasi-static elastic tendons", "quasi_static", True, None),
    ("myodyn calibrated, dynamic elastic tendons", "elastic", True, None),
    ("myodyn uncalibrated", "rigid", False, None),
    ("CEINMS-RT calibrated", "rigid", False, ceinms_file),
]:
    config = copy.deepcopy(base)
    config["subject"]["tendon"] = tendon
    if subject is not None:
        config["subject"]["file"] = str(subject)
        # CEINMS's recursive activation has no first-order time constants to calibrate.
        config["calibration"]["parameter"] = [
            p for p in config["calibration"]["parameter"] if not p["name"].endswith("activation_time_constant_s")
        ]
    result = (myodyn.calibrate if calibrated else myodyn.run)(config, base_dir=configs)
    results[label] = result
    agreement = result.agreement()
    agreement["run"] = label
    rows.append(agreement)

table = pd.concat(rows)
calibration_trials = set(base["calibration"]["trials"])
table["trial"] = [f"{t} ({'calibration' if t in calibration_trials else 'validation'})" for t in table["trial"]]
r2 = table.pivot_table(index=["trial", "dof"], columns="run", values="r_squared", sort=False)
print(r2.round(3).to_string())

calibrated = results["myodyn calibrated"]
print(calibrated.parameters[["parameter", "calibrated", "ci95_half_width"]].head(8).to_string(index=False))
for warning in calibrated.warnings[:3]:
    print("warning:", warning)

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    plt = None
if plt is not None:
    moments = calibrated.moments["walk45"]
    window = moments.loc[10.0:16.0]
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(window.index, window["ankle_angle_r_inverse_dynamics"], label="inverse dynamics", color="k")
    ax.plot(window.index, window["ankle_angle_r_model"], label="myodyn calibrated", color="tab:red")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ankle moment (N·m)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(root / "docs/python_walk45_ankle.png", dpi=110)
    print("wrote docs/python_walk45_ankle.png")
