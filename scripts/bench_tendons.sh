#!/usr/bin/env bash
# Rigid, quasi-static and dynamic elastic tendons measured in one run (docs/PERFORMANCE.md,
# "Fibre dynamics"): the muscle series benchmark, OpenSim 4.6's forward simulation of one muscle
# (needs `pip install opensim==4.6`), and `myodyn calibrate configs/gait_lowerlimb.toml` with
# each tendon.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
cargo bench -p myodyn-muscle --bench evaluate -- "series|sequence" --warm-up-time 1 --measurement-time 3 \
  2>&1 | grep -E "^muscle|thrpt:" | grep -v "%"
python3 scripts/bench_fiber_dynamics_opensim.py 2>&1 | grep "^OpenSim" || echo "(OpenSim not installed: pip install opensim==4.6)"
work=$(mktemp -d)
for tendon in rigid quasi_static elastic; do
  sed "s/^tendon = \"rigid\"/tendon = \"$tendon\"/; s#\"\.\./#\"$PWD/#g; s#\"subjects/#\"$PWD/configs/subjects/#g; s#$PWD/runs/[a-z_]*#$work/$tendon#" \
    configs/gait_lowerlimb.toml > "$work/$tendon.toml"
  start=$(date +%s.%N)
  ./target/release/myodyn calibrate "$work/$tendon.toml" > "$work/$tendon.log" 2>&1
  end=$(date +%s.%N)
  echo "calibrate, $tendon tendons: $(echo "$end - $start" | bc) s; $(grep 'polish' "$work/$tendon.log" | tail -1); $(grep 'walk45 (validation)' "$work/$tendon.log" | head -1)"
done
rm -rf "$work"
