#!/usr/bin/env bash
# Static-optimisation frames/s: myodyn (criterion) and scipy SLSQP on the same frames, one run.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench -p myodyn-optim --bench static_opt -- --noplot 2>&1 | grep -E "^static|thrpt:"
python3 scripts/bench_so_scipy.py
