"""Where run81's corrupted inverse dynamics are (docs/VALIDATION.md, "Where run81's corruption
is"): for each run81 window of a myodyn run folder, the strides the swing rule flags against
the clean ones, split into their swing half (the knee flexed past the middle of its range, as
the rule takes it) and their stance half. Inverse dynamics only decide; the model's R² on each
half is listed for information.

    python3 scripts/run81_corruption.py [RUN_FOLDER]     (default runs/gait_benchmark/calibrated)

Needs numpy and pandas.
"""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def sto(path):
    with open(path) as f:
        for i, line in enumerate(f):
            if line.strip().lower() == "endheader":
                break
    return pd.read_csv(path, sep="\t", skiprows=i + 1)


def r2(model, reference):
    return 1 - np.sum((model - reference) ** 2) / np.sum((reference - reference.mean()) ** 2)


def main():
    run = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "runs/gait_benchmark/calibrated"
    kinematics = sto(ROOT / "data/gait_lowerlimb/run81/ik.sto")
    print("| trial | strides | n | half | ID ankle mean (N·m) | ID ankle peak (N·m) | ID knee mean (N·m) | model ankle R² | model knee R² |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for trial in ["run81_first20", "run81_rest"]:
        moments = sto(run / trial / "moments.sto")
        cycles = pd.read_csv(run / trial / "cycles.csv", dtype={"flag": str}).fillna({"flag": ""})
        time = moments["time"].to_numpy()
        knee = np.interp(time, kinematics["time"], kinematics["knee_angle_r"])
        # The rule's swing: the knee beyond the threshold it segments on (falling crossing:
        # below the middle of the 10th-90th percentile range).
        threshold = 0.5 * (np.percentile(knee, 10) + np.percentile(knee, 90))
        for group, label in [("", "clean"), ("swing_moment", "flagged by the swing rule")]:
            chosen = cycles[cycles["flag"] == group]
            for half in ["stance", "swing"]:
                frames = []
                for _, c in chosen.iterrows():
                    index = np.where((time >= c.start_s) & (time < c.end_s))[0]
                    swing = knee[index] < threshold
                    frames.append(index[swing] if half == "swing" else index[~swing])
                frames = np.concatenate(frames)
                ankle_id = moments["ankle_angle_r_inverse_dynamics"].to_numpy()[frames]
                knee_id = moments["knee_angle_r_inverse_dynamics"].to_numpy()[frames]
                ankle_model = moments["ankle_angle_r_model"].to_numpy()[frames]
                knee_model = moments["knee_angle_r_model"].to_numpy()[frames]
                peak = ankle_id[np.argmax(np.abs(ankle_id))]
                print(
                    f"| {trial} | {label} | {len(chosen)} | {half} | {ankle_id.mean():.1f} | {peak:.1f} | "
                    f"{knee_id.mean():.1f} | {r2(ankle_model, ankle_id):.3f} | {r2(knee_model, knee_id):.3f} |"
                )


if __name__ == "__main__":
    main()
