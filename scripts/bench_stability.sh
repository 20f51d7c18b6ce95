#!/usr/bin/env bash
# The seed's 1,030,301-point agonist-antagonist grid (docs/PERFORMANCE.md, "Stability study"):
# `myodyn stability` on 2 cores and on 1, and the same scan in numpy with OpenSim 4.6's curves
# (needs `pip install opensim==4.6 numpy`), in one run. The grid's time is the one stability.json
# reports per family (the simulations of Figures 3 and 5 are timed as the whole command).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
work=$(mktemp -d)
for threads in 2 1; do
  start=$(date +%s.%N)
  RAYON_NUM_THREADS=$threads ./target/release/myodyn stability -o "$work/t$threads" > /dev/null
  end=$(date +%s.%N)
  python3 - "$work/t$threads/stability.json" "$threads" "$(echo "$end - $start" | bc)" <<'PY'
import json, sys
study = json.load(open(sys.argv[1]))
grids = ", ".join("%s %.3f s" % (f["family"], f["seconds"]) for f in study["families"])
print("myodyn, %s thread(s): grid per family %s; whole command (4 grids + simulations) %s s" % (sys.argv[2], grids, sys.argv[3]))
PY
done
python3 tests/fixtures/make_stability_fixture.py "$work/numpy.json" 2>/dev/null | grep numpy \
  || echo "(OpenSim not installed: pip install opensim==4.6)"
rm -rf "$work"
