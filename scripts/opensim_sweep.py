"""A coordinate sweep of an OpenSim model for `myodyn fit-paths` (docs/subject.md, "Fitted
polynomial paths"): muscle-tendon lengths and moment arms at sampled joint angles, so that
OpenSim is needed once per model.

    python scripts/opensim_sweep.py MODEL.osim -o DIR --coordinates hip_flexion_r,knee_angle_r,... \
        [--ranges-from ik1.sto,ik2.sto] [--margin-deg 5] [--samples 1500] [--muscles a,b | --suffix _r] \
        [--seed 1]

The ranges are each coordinate's range over the --ranges-from motions (e.g. a lab's gait
trials), widened by --margin-deg on both sides; without motions, the coordinate's own range in the
model. The samples are a Latin hypercube over those ranges (each coordinate's range cut into
--samples strata, one sample per stratum, strata paired at random; seeded), every other
coordinate at its default value. Writes, on a clock that is the sample index (0, 1, 2, ...):

    DIR/coordinates.sto             the sampled coordinates (rad)
    DIR/muscle_tendon_lengths.sto   Muscle.getLength (m)
    DIR/moment_arms_<coord>.sto     Muscle.computeMomentArm (m, r = -dl/dq, OpenSim's sign;
                                    below 1e-9 m written as 0)

With OpenSim 4.6's Python package (pip install opensim==4.6).
"""
import argparse
import os
import random
import sys

import opensim as osim


def write_sto(path, name, labels, rows):
    with open(path, "w") as f:
        f.write(f"{name}\nversion=1\nnRows={len(rows)}\nnColumns={len(labels) + 1}\ninDegrees=no\nendheader\n")
        f.write("time\t" + "\t".join(labels) + "\n")
        for k, row in enumerate(rows):
            f.write(f"{k}\t" + "\t".join(f"{v:.15g}" for v in row) + "\n")


def column_label(labels, coordinate):
    """The column of `coordinate`: its own name, or the path OpenSim 4's states and Moco tables
    label it with (/jointset/<joint>/<coordinate>/value); None where there is neither."""
    if coordinate in labels:
        return coordinate
    paths = [
        label
        for label in labels
        if label.startswith("/jointset/") and label.endswith(f"/{coordinate}/value") and label.count("/") == 4
    ]
    return paths[0] if len(paths) == 1 else None


def motion_ranges(paths, coordinates, model):
    low = {c: float("inf") for c in coordinates}
    high = {c: float("-inf") for c in coordinates}
    coordinate_set = model.getCoordinateSet()
    for path in paths:
        storage = osim.Storage(path)
        labels = [storage.getColumnLabels().get(i) for i in range(storage.getColumnLabels().getSize())]
        for c in coordinates:
            label = column_label(labels, c)
            if label is None:
                sys.exit(f"{path}: no column '{c}' (nor /jointset/<joint>/{c}/value)")
            column = osim.ArrayDouble()
            storage.getDataColumn(label, column)
            values = [column.get(i) for i in range(column.getSize())]
            # Converted here, not by the model's engine: it knows coordinates by name only.
            if storage.isInDegrees() and coordinate_set.get(c).getMotionType() == osim.Coordinate.Rotational:
                values = [v * 3.141592653589793 / 180.0 for v in values]
            low[c] = min(low[c], min(values))
            high[c] = max(high[c], max(values))
    return low, high


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--coordinates", required=True, help="comma-separated rotational coordinates to sweep")
    parser.add_argument("--ranges-from", default="", help="comma-separated motions (.mot/.sto) whose ranges are swept")
    parser.add_argument("--margin-deg", type=float, default=5.0)
    parser.add_argument("--samples", type=int, default=1500)
    parser.add_argument("--muscles", default="", help="only these muscles")
    parser.add_argument("--suffix", default="", help="only the muscles whose name ends so (e.g. _r)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)

    model = osim.Model(args.model)
    state = model.initSystem()
    coordinate_set = model.getCoordinateSet()
    coordinates = args.coordinates.split(",")
    for c in coordinates:
        if not coordinate_set.contains(c):
            sys.exit(f"{args.model} has no coordinate '{c}'")
        coordinate_set.get(c).setLocked(state, False)
    if args.ranges_from:
        low, high = motion_ranges(args.ranges_from.split(","), coordinates, model)
        margin = args.margin_deg * 3.141592653589793 / 180.0
        low = {c: v - margin for c, v in low.items()}
        high = {c: v + margin for c, v in high.items()}
    else:
        low = {c: coordinate_set.get(c).getRangeMin() for c in coordinates}
        high = {c: coordinate_set.get(c).getRangeMax() for c in coordinates}

    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    if args.muscles:
        wanted = args.muscles.split(",")
        missing = [m for m in wanted if m not in names]
        if missing:
            sys.exit(f"{args.model} has no muscle {', '.join(missing)}")
        names = wanted
    if args.suffix:
        names = [n for n in names if n.endswith(args.suffix)]

    rng = random.Random(args.seed)
    n = args.samples
    strata = {}
    for c in coordinates:
        order = list(range(n))
        rng.shuffle(order)
        strata[c] = [low[c] + (high[c] - low[c]) * (k + rng.random()) / n for k in order]

    samples, lengths = [], []
    arms = {c: [] for c in coordinates}
    for k in range(n):
        q = [strata[c][k] for c in coordinates]
        for c, v in zip(coordinates, q):
            coordinate_set.get(c).setValue(state, v, False)
        model.assemble(state)
        model.realizePosition(state)
        # As assembled (a model with constraints may move what was set).
        samples.append([coordinate_set.get(c).getValue(state) for c in coordinates])
        lengths.append([muscles.get(m).getLength(state) for m in names])
        for c in coordinates:
            row = []
            for m in names:
                r = muscles.get(m).computeMomentArm(state, coordinate_set.get(c))
                row.append(0.0 if abs(r) < 1e-9 else r)
            arms[c].append(row)

    os.makedirs(args.output, exist_ok=True)
    out = lambda f: os.path.join(args.output, f)
    write_sto(out("coordinates.sto"), "CoordinateSweep", coordinates, samples)
    write_sto(out("muscle_tendon_lengths.sto"), "MuscleTendonLengths", names, lengths)
    for c in coordinates:
        write_sto(out(f"moment_arms_{c}.sto"), f"MomentArms_{c}", names, arms[c])
    ranges = ", ".join(f"{c} [{low[c]:.3f}, {high[c]:.3f}]" for c in coordinates)
    print(f"wrote {n} samples of {len(names)} muscles to {args.output} (rad: {ranges})")


if __name__ == "__main__":
    main()
