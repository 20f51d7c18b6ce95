#!/usr/bin/env bash
# Muscle evaluation benchmark: myodyn (criterion) and OpenSim's Python bindings in one run.
# Needs: pip install opensim.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench -p myodyn-muscle --bench evaluate -- --noplot 2>&1 | grep -E "^muscle|thrpt:"
python3 scripts/bench_muscle_opensim.py 2>/dev/null | grep evaluations
