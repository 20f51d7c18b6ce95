"""Peers of crates/myodyn-io/benches/tables.rs, on the same files in the same run
(scripts/bench_tables.sh): pandas.read_csv and numpy.loadtxt on a 60 s x 16 channel x 2 kHz EMG
table written as OpenSim .sto and as CSV (9 significant digits, as OpenSim writes) and as the
two writers labs' Python scripts use, numpy.savetxt (%.18e, 19 digits) and pandas.to_csv
(shortest round trip, up to 17 digits), the .sto again with spaces for tabs (as SIMM-era .mot
files and MATLAB's save -ascii separate cells), the .sto with channel 4 NaN throughout (a sensor
not connected; myodyn reads it with allow_gaps), three acquisition systems' CSV exports of 60 s
in their layouts (Delsys EMGworks and Trigno Discover, Vicon Nexus; pandas.read_csv of their
numbers, numpy.loadtxt cannot read their empty cells), the real OpenSim inverse dynamics of
data/gait_lowerlimb/walk36/id.sto, and ezc3d on data/c3d/mega.c3d.

    python3 scripts/bench_tables.py make DIR    # DIR/emg_60s.sto, .csv, _numpy.csv, _pandas.csv, _spaces.sto, _gaps.sto, _emgworks.csv, _discover.csv, _nexus.csv
    python3 scripts/bench_tables.py time DIR    # time the peers (best of 5)
    python3 scripts/bench_tables.py interleave DIR [ROUNDS]  # myodyn, pandas and numpy by turns

`interleave` times myodyn's reads in the `readtime` example (crates/myodyn-io/examples, built
by scripts/bench_tables.sh), asked for one read at a time, between one read by pandas and one
by numpy of the same file: round after round, so that the three are timed in the same minutes
on a machine whose speed drifts. It prints the median of each and the ratios of the medians.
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
    emgworks(d, rng)
    discover(d, rng)
    nexus(d, rng)


# A Delsys EMGworks export as EMGworks writes one (tests/fixtures/make_emgworks_fixture.py):
# 16 Trigno EMG channels at 1259.259259 Hz and 4 accelerometer axes at 148.148148 Hz, 60 s, each
# channel with its own X[s] column, the slower channels' cells empty past their end.
EMGWORKS_LABEL_LINES = 20


# A Vicon Nexus "Export CSV" (tests/fixtures/make_nexus_fixture.py): a Devices section of two force
# plates (Fx..Mz) and 8 EMG at 1080 Hz (18 sub frames of a 60 Hz frame), 60 s, each value an ADC
# count times 2^-12 printed by Python's repr as Nexus prints them (-0.01220703125), then a
# Trajectories section of 40 markers at 60 Hz.
NEXUS_DEVICE_ROWS = 64800


def nexus(d, rng):
    names = [f"{f}{a}" for _ in range(2) for f in "FM" for a in "xyz"]
    names += [f"EMG{k + 1}" for k in range(8)]
    devices = []
    for plate in (1, 2):
        for kind in ("Force", "Moment"):
            devices += [f"Imported AMTI OR6 Series Force Plate #{plate} - {kind}", "", ""]
    devices += ["Imported Delsys Trigno EMG 1.2 #1 - EMG"] + [""] * 7
    units = ["N"] * 3 + ["Nmm"] * 3 + ["N"] * 3 + ["Nmm"] * 3 + ["V"] * 8
    counts = rng.integers(-4096, 4096, size=(NEXUS_DEVICE_ROWS, len(names)))
    lines = ["Devices", "1080", ",," + ",".join(devices), "Frame,Sub Frame," + ",".join(names),
             ",," + ",".join(units)]
    for i in range(NEXUS_DEVICE_ROWS):
        frame, sub = divmod(i, 18)
        lines.append(f"{frame + 1},{sub}," + ",".join(repr(float(c) / 4096.0) for c in counts[i]))
    markers = [f"M{k:02d}" for k in range(40)]
    lines += ["", "Trajectories", "60", ",," + ",".join(f"Subject:{m},," for m in markers).rstrip(","),
              "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in markers), ",," + ",".join("mm,mm,mm" for _ in markers)]
    positions = 1000.0 * rng.standard_normal((NEXUS_DEVICE_ROWS // 18, 3 * len(markers)))
    for f in range(NEXUS_DEVICE_ROWS // 18):
        lines.append(f"{f + 1}," + "," + ",".join(f"{v:.5f}" for v in positions[f]))
    with open(f"{d}/emg_60s_nexus.csv", "w", newline="\r\n") as out:
        out.write("\n".join(lines) + "\n")


# A Delsys Trigno Discover 2.x export (tests/fixtures/make_discover_fixture.py): 8 Avanti sensors,
# each an EMG at 1259.2593 Hz in mV and an accelerometer axis at 148.1481 Hz, 60 s, cells separated
# by ", ", times and values with 7 decimals, a markers table right of the first two rows.
DISCOVER_HEAD_LINES = 8


def discover(d, rng):
    seconds, emg_rate, acc_rate = 60.0, 1259.2593, 148.1481
    sensors = [f"Avanti Sensor {k + 1} ({75923 + k})" for k in range(8)]
    channels = []  # (name, unit, rate, times, values)
    for _ in sensors:
        for name, unit, rate, scale in [("EMG 1", "mV", emg_rate, 1e-2), ("ACC X", "G", acc_rate, 1.0)]:
            points = int(seconds * rate)
            channels.append((name, unit, rate, [f"{k / rate:.7f}" for k in range(points)],
                             [f"{v:.7f}" for v in scale * rng.standard_normal(points)]))
    head = [
        "Application:, Trigno Discover (2.1.0.7)",
        "Date/Time:, 2026/12/17 10:30:00",
        f"Collection Length (seconds):, {len(channels[0][3]) / emg_rate:.4f}",
        ", , , , ".join(sensors) + ", , , ",
        ", , , , ".join("sensor mode: 65" for _ in sensors) + ", , , ",
        ", ".join(f"{c[0]} Time Series (s), {c[0]} ({c[1]})" for c in channels),
        ", " + ", , ".join(f"{c[2]:.4f} Hz" for c in channels),
        ", " + ", , ".join(f"{1 / c[2]:.6f} s" for c in channels) + ", , Type, Name, Label, Time (s), , Pair",
    ]
    assert len(head) == DISCOVER_HEAD_LINES
    markers = [("General", "Start", "Start", "0.1000000"), ("General", "End", "End", "0.7000000")]
    with open(f"{d}/emg_60s_discover.csv", "w", newline="\r\n") as f:
        f.write("\n".join(head) + "\n")
        for i in range(len(channels[0][3])):
            cells = []
            for c in channels:
                cells += [c[3][i], c[4][i]] if i < len(c[3]) else ["", ""]
            row = ", ".join(cells)
            if i < len(markers):
                row += ", , " + ", ".join(markers[i]) + ", , "
            f.write(row + "\n")


def emgworks(d, rng):
    seconds = 60.0
    channels = [(f"Mini sensor {k + 1}: EMG {k + 1}", 1259.259259, "V") for k in range(16)]
    channels += [(f"Mini sensor {k + 1}: ACC.X {k + 1}", 148.148148, "g") for k in range(4)]
    assert len(channels) == EMGWORKS_LABEL_LINES
    width = 2 * len(channels)
    columns = []
    for name, rate, unit in channels:
        points = int(seconds * rate)
        scale = 1e-4 if "EMG" in name else 1.0
        columns.append([f"{k / rate:.7g}" for k in range(points)])
        columns.append([f"{v:.7g}" for v in scale * rng.standard_normal(points)])
    rows = max(len(c) for c in columns)
    pad = "," * (width - 1)
    with open(f"{d}/emg_60s_emgworks.csv", "w") as f:
        for (name, rate, unit), values in zip(channels, columns[1::2]):
            f.write(f"Label: {name} Sampling frequency: {rate:.6e}".replace("e+0", "e+00") + f" Number of points: {len(values)} "
                    f"start: 0.000000e+000 Unit: {unit} Domain Unit: s{pad}\n")
        f.write(f"Start Trigger Method: None{pad}\nStop Trigger Method: None{pad}\n {pad}\n")
        f.write(",".join(c for name, _, _ in channels for c in ("X[s]", name)) + "\n")
        for i in range(rows):
            f.write(",".join(c[i] if i < len(c) else "" for c in columns) + "\n")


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


def peers(d):
    """Each file, and how pandas and numpy read it (None: numpy cannot)."""
    import pandas as pd
    tab, runs = "\t", r"\s+"
    files = []
    for name, sep, skip in [("emg_60s.sto", tab, 6), ("emg_60s.csv", ",", 0),
                            ("emg_60s_spaces.sto", runs, 6), ("emg_60s_gaps.sto", tab, 6),
                            ("emg_60s_numpy.csv", ",", 0), ("emg_60s_pandas.csv", ",", 0)]:
        path = f"{d}/{name}"
        delimiter = "," if sep == "," else None
        files.append((name, path,
                      lambda p=path, s=sep, k=skip: pd.read_csv(p, sep=s, skiprows=k),
                      lambda p=path, dl=delimiter, k=skip + 1: np.loadtxt(p, delimiter=dl, skiprows=k)))
    # numpy.loadtxt cannot read the empty cells of the slower channels.
    delsys = f"{d}/emg_60s_emgworks.csv"
    files.append(("emg_60s_emgworks.csv (Delsys)", delsys,
                  lambda: pd.read_csv(delsys, skiprows=EMGWORKS_LABEL_LINES + 3), None))
    vicon = f"{d}/emg_60s_nexus.csv"
    files.append(("emg_60s_nexus.csv (Vicon)", vicon,
                  lambda: pd.read_csv(vicon, skiprows=[0, 1, 2, 4], nrows=NEXUS_DEVICE_ROWS), None))
    trigno = f"{d}/emg_60s_discover.csv"
    files.append(("emg_60s_discover.csv (Delsys)", trigno,
                  # the column names as its header; the rows of rates and periods skipped
                  lambda: pd.read_csv(trigno, skiprows=[0, 1, 2, 3, 4, 6, 7], usecols=range(32),
                                      skipinitialspace=True), None))
    real = "data/gait_lowerlimb/walk36/id.sto"
    files.append(("walk36 id.sto (real)", real,
                  lambda: pd.read_csv(real, sep=tab, skiprows=6),
                  lambda: np.loadtxt(real, skiprows=7)))
    try:
        import ezc3d
        mega = "data/c3d/mega.c3d"
        files.append(("mega.c3d (ezc3d)", mega, lambda: ezc3d.c3d(mega)["data"]["analogs"], None))
    except ImportError:
        print("ezc3d not installed (pip install ezc3d): mega.c3d left out")
    return files


def interleave(d, rounds=11):
    import os
    import subprocess
    readtime = "target/release/examples/readtime"
    if not os.path.exists(readtime):
        sys.exit(f"{readtime} not found: build it first with "
                 "`cargo build --release -p myodyn-io --example readtime` (scripts/bench_tables.sh does)")
    server = subprocess.Popen([readtime, "--serve"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env={**os.environ, "MALLOC_ARENA_MAX": "1"})

    def myodyn(path):
        server.stdin.write(path + "\n")
        server.stdin.flush()
        answer = server.stdout.readline().strip()
        if not answer or answer.startswith("error"):
            sys.exit(f"readtime: {answer or 'no answer'}")
        return float(answer)

    def timed(f):
        start = time.perf_counter()
        f()
        return time.perf_counter() - start

    def median(x):
        return sorted(x)[len(x) // 2] * 1e3

    print(f"{rounds} rounds, each: one read by myodyn, one by pandas, one by numpy.loadtxt; medians (ms), "
          "their ratios, and the medians of the rounds' own ratios (reads a second apart: the machine's "
          "slower minutes cancel)")
    print("| file | myodyn | pandas | loadtxt | × pandas | × loadtxt | × pandas, by round | × loadtxt, by round |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, path, pandas, loadtxt in peers(d):
        mine, theirs, numpys = [], [], []
        # One read each first: the file in the page cache, each reader's code and tables warm.
        myodyn(path), pandas(), loadtxt and loadtxt()
        for _ in range(rounds):
            mine.append(myodyn(path))
            theirs.append(timed(pandas))
            if loadtxt:
                numpys.append(timed(loadtxt))
        m, p = median(mine), median(theirs)
        n = f"{median(numpys):.1f}" if numpys else ""
        xn = f"{median(numpys) / m:.1f}×" if numpys else ""
        by_round = median([b / a for a, b in zip(mine, theirs)]) / 1e3
        xn_round = f"{median([b / a for a, b in zip(mine, numpys)]) / 1e3:.1f}×" if numpys else ""
        print(f"| {name} | {m:.2f} | {p:.1f} | {n} | {p / m:.1f}× | {xn} | {by_round:.1f}× | {xn_round} |",
              flush=True)
    server.stdin.close()
    server.wait()


if __name__ == "__main__":
    if sys.argv[1] == "interleave":
        interleave(sys.argv[2], *[int(a) for a in sys.argv[3:4]])
    else:
        {"make": make, "time": run}[sys.argv[1]](sys.argv[2])
