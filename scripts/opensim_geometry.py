"""Muscle-tendon lengths, lengthening speeds and moment arms from an OpenSim model and a motion,
in the files a myodyn [[trial]] reads (docs/subject.md, "Geometry from an OpenSim model").

OpenSim's AnalyzeTool/MuscleAnalysis writes no speeds, and moment arms only with
compute_moments; this script writes all three, on the motion's own clock, with OpenSim 4.6's
Python package (pip install opensim==4.6):

    python scripts/opensim_geometry.py MODEL.osim MOTION.mot -o DIR \
        [--coordinates knee_angle_r,ankle_angle_r] [--muscles a,b,...]

writes DIR/muscle_tendon_lengths.sto (m), DIR/muscle_tendon_velocities.sto (m/s, lengthening
positive) and DIR/moment_arms_<coordinate>.sto (m, r = −∂l/∂q, OpenSim's sign), and prints the
[[trial]] keys that read them. Procedure (data/README.md): every coordinate of the motion set per
frame (degrees converted for rotational coordinates, translations kept), coordinate speeds from
the analytic derivative of OpenSim's interpolating quintic GCV spline of each coordinate (as
AnalyzeTool fits a coordinates file), the state realised to velocity; Muscle.getLength,
getLengtheningSpeed and computeMomentArm; moment arms below 1e-9 m written as 0.
"""
import argparse
import math
import os
import sys

import opensim as osim


def write_sto(path, name, times, labels, rows):
    with open(path, "w") as f:
        f.write(f"{name}\nversion=1\nnRows={len(times)}\nnColumns={len(labels) + 1}\ninDegrees=no\nendheader\n")
        f.write("time\t" + "\t".join(labels) + "\n")
        for t, row in zip(times, rows):
            f.write(f"{t!r}\t" + "\t".join(f"{v:.12g}" for v in row) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("motion")
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--coordinates", default="", help="moment arms about these (default: every coordinate of the motion the model has, translations excepted)")
    parser.add_argument("--muscles", default="", help="only these muscles (default: all)")
    args = parser.parse_args(argv)

    model = osim.Model(args.model)
    state = model.initSystem()
    coordinate_set = model.getCoordinateSet()
    for i in range(coordinate_set.getSize()):
        coordinate_set.get(i).setLocked(state, False)
    storage = osim.Storage(args.motion)
    labels = [storage.getColumnLabels().get(i) for i in range(storage.getColumnLabels().getSize())]
    in_degrees = storage.isInDegrees()
    # Radians for the spline; translations as they are.
    present = [c for c in labels[1:] if coordinate_set.contains(c)]
    if not present:
        sys.exit(f"{args.motion}: none of its columns is a coordinate of {args.model}")
    rotational = {c: coordinate_set.get(c).getMotionType() == osim.Coordinate.Rotational for c in present}
    if in_degrees:
        model.getSimbodyEngine().convertDegreesToRadians(storage)
    splines = osim.GCVSplineSet(5, storage)
    times = osim.ArrayDouble()
    storage.getTimeColumn(times)
    times = [times.get(i) for i in range(times.getSize())]

    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    if args.muscles:
        wanted = args.muscles.split(",")
        missing = [m for m in wanted if m not in names]
        if missing:
            sys.exit(f"{args.model} has no muscle {', '.join(missing)}; its muscles are {', '.join(names)}")
        names = wanted
    coordinates = args.coordinates.split(",") if args.coordinates else [c for c in present if rotational[c]]
    for c in coordinates:
        if not coordinate_set.contains(c):
            sys.exit(f"{args.model} has no coordinate '{c}'")

    lengths, speeds = [], []
    arms = {c: [] for c in coordinates}
    for t in times:
        for c in present:
            spline = splines.get(c)
            coordinate_set.get(c).setValue(state, spline.calcValue(osim.Vector(1, t)), False)
            coordinate_set.get(c).setSpeedValue(state, spline.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, t)))
        model.realizeVelocity(state)
        lengths.append([muscles.get(n).getLength(state) for n in names])
        speeds.append([muscles.get(n).getLengtheningSpeed(state) for n in names])
        for c in coordinates:
            row = []
            for n in names:
                r = muscles.get(n).computeMomentArm(state, coordinate_set.get(c))
                row.append(0.0 if abs(r) < 1e-9 else r)
            arms[c].append(row)

    os.makedirs(args.output, exist_ok=True)
    out = lambda f: os.path.join(args.output, f)
    write_sto(out("muscle_tendon_lengths.sto"), "MuscleTendonLengths", times, names, lengths)
    write_sto(out("muscle_tendon_velocities.sto"), "MuscleTendonLengtheningSpeeds", times, names, speeds)
    for c in coordinates:
        write_sto(out(f"moment_arms_{c}.sto"), f"MomentArms_{c}", times, names, arms[c])
    print(f"muscle_tendon_lengths = {out('muscle_tendon_lengths.sto')!r}")
    print(f"muscle_tendon_velocities = {out('muscle_tendon_velocities.sto')!r}")
    print("moment_arms = { " + ", ".join(f"{c} = {out('moment_arms_' + c + '.sto')!r}" for c in coordinates) + " }")


if __name__ == "__main__":
    main()
