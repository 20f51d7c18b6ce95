"""Peers of crates/myodyn-io/benches/tables.rs, on the same files in the same run
(scripts/bench_tables.sh): pandas.read_csv and numpy.loadtxt on a 60 s x 16 channel x 2 kHz EMG
table written as OpenSim .sto and as CSV (9 significant digits, as OpenSim writes) and as the
two writers labs' Python scripts use, numpy.savetxt (%.18e, 19 digits) and pandas.to_csv
(shortest round trip, up to 17 digits), the .sto again with spaces for tabs (as SIMM-era .mot
files and MATLAB's save -ascii separate cells), the .sto with channel 4 NaN throughout (a sensor
not connected; myodyn reads it with allow_gaps), the real OpenSim inverse dynamics of data/gait_lowerlimb/walk36/id.sto, and ezc3d on data/c3d/mega.c3d.

    python3 scripts/bench_tables.py make DIR    # DIR/emg_60s.sto, .csv, _numpy.csv, _pandas.csv, _spaces.sto, _gaps.sto
    python3 scripts/bench_tables.py time DIR    # time the peers (best of 5)
"""
import sys
import time

import numpy as np


def make(d):
    import os
    os.makedirs(d, exist_ok=True)
    rate, seconds, channels = 2000.0, 60.0, 16
    n = int(rate * seconds)
    rng = np.random.default_rng(1)
    t = np.arange(n) / rate
    data = 1e-4 * rng.standard_normal((n, channels))
    labels = [f"EMG{k + 1:02d}" for k in range(channels)]
    rows = "\n".join("\t".join(f"{v:.9g}" for v in (t[i], *data[i])) for i in range(n))
    with open(f"{d}/emg_60s.sto", "w") as f:
        f.write(f"emg\nversion=1\nnRows={n}\nnColumns={channels + 1}\ninDegrees=no\nendheader\n")
        f.write("time\t" + "\t".join(labels) + "\n" + rows + "\n")
    with open(f"{d}/emg_60s_spaces.sto", "w") as f:
        f.write(f"emg\nversion=1\nnRows={n}\nnColumns={channels + 1}\ninDegrees=no\nendheader\n")
        f.write("time " + " ".join(labels) + "\n" + rows.replace("\t", " ") + "\n")
    gaps = "\n".join("\t".join("NaN" if k == 4 else f"{v:.9g}" for k, v in enumerate((t[i], *data[i])))
                     for i in range(n))
    with open(f"{d}/emg_60s_gaps.sto", "w") as f:
        f.write(f"emg\nversion=1\nnRows={n}\nnColumns={channels + 1}\ninDegrees=no\nendheader\n")
        f.write("time\t" + "\t".join(labels) + "\n" + gaps + "\n")
    with open(f"{d}/emg_60s.csv", "w") as f:
        f.write("time," + ",".join(labels) + "\n" + rows.replace("\t", ",") + "\n")
    table = np.column_stack([t, data])
    np.savetxt(f"{d}/emg_60s_numpy.csv", table, delimiter=",", header=",".join(["time", *labels]),
               comments="")
    import pandas as pd
    pd.DataFrame(table, columns=["time", *labels]).to_csv(f"{d}/emg_60s_pandas.csv", index=False)


def best(f, k=5):
    times = []
    for _ in range(k):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def run(d):
    import pandas as pd
    sto, csv = f"{d}/emg_60s.sto", f"{d}/emg_60s.csv"
    print(f"pandas.read_csv csv: {best(lambda: pd.read_csv(csv)) * 1e3:.1f} ms")
    tab = "\t"
    print(f"pandas.read_csv sto: {best(lambda: pd.read_csv(sto, sep=tab, skiprows=6)) * 1e3:.1f} ms")
    print(f"numpy.loadtxt csv: {best(lambda: np.loadtxt(csv, delimiter=',', skiprows=1), 3) * 1e3:.1f} ms")
    print(f"numpy.loadtxt sto: {best(lambda: np.loadtxt(sto, skiprows=7), 3) * 1e3:.1f} ms")
    for name in ["emg_60s_numpy.csv", "emg_60s_pandas.csv"]:
        path = f"{d}/{name}"
        print(f"pandas.read_csv {name}: {best(lambda: pd.read_csv(path)) * 1e3:.1f} ms")
        print(f"numpy.loadtxt {name}: {best(lambda: np.loadtxt(path, delimiter=',', skiprows=1), 3) * 1e3:.1f} ms")
    spaces, runs = f"{d}/emg_60s_spaces.sto", r"\s+"
    print(f"pandas.read_csv emg_60s_spaces.sto: {best(lambda: pd.read_csv(spaces, sep=runs, skiprows=6)) * 1e3:.1f} ms")
    print(f"numpy.loadtxt emg_60s_spaces.sto: {best(lambda: np.loadtxt(spaces, skiprows=7), 3) * 1e3:.1f} ms")
    gapped = f"{d}/emg_60s_gaps.sto"
    print(f"pandas.read_csv emg_60s_gaps.sto: {best(lambda: pd.read_csv(gapped, sep=tab, skiprows=6)) * 1e3:.1f} ms")
    print(f"numpy.loadtxt emg_60s_gaps.sto: {best(lambda: np.loadtxt(gapped, skiprows=7), 3) * 1e3:.1f} ms")
    # A real OpenSim output (inverse dynamics of walk36: tabs and padded cells).
    real = "data/gait_lowerlimb/walk36/id.sto"
    print(f"pandas.read_csv walk36_id.sto: {best(lambda: pd.read_csv(real, sep=tab, skiprows=6)) * 1e3:.1f} ms")
    print(f"numpy.loadtxt walk36_id.sto: {best(lambda: np.loadtxt(real, skiprows=7), 3) * 1e3:.1f} ms")
    try:
        import ezc3d
        path = "data/c3d/mega.c3d"
        print(f"ezc3d mega.c3d: {best(lambda: ezc3d.c3d(path)['data']['analogs']) * 1e3:.1f} ms")
    except ImportError:
        print("ezc3d not installed (pip install ezc3d)")


if __name__ == "__main__":
    {"make": make, "time": run}[sys.argv[1]](sys.argv[2])
