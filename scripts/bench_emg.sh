#!/usr/bin/env bash
# EMG chain benchmark: myodyn (criterion) against scipy on the same signals, in one run.
# Needs: pip install scipy numpy. Results go in docs/PERFORMANCE.md by hand.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench -p myodyn-emg --bench chain -- --noplot 2>&1 | grep -E "emg_chain|time:|thrpt:"
python3 scripts/bench_emg_scipy.py
