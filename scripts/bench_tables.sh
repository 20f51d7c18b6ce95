#!/usr/bin/env bash
# Reading tables: myodyn (criterion, on 2 threads and on 1) against pandas.read_csv,
# numpy.loadtxt and ezc3d on the same files, in one run; then the three by turns, read for read
# (scripts/bench_tables.py interleave). Needs: pip install numpy pandas ezc3d.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=/tmp/myodyn_bench_tables
[ -f "$dir/emg_60s_nexus.csv" ] || python3 scripts/bench_tables.py make "$dir"
ls -la "$dir"
MYODYN_BENCH_DIR=$dir cargo bench -p myodyn-io --bench tables -- --noplot 2>&1 | grep -E "^read/|time:"
echo "one thread:"
RAYON_NUM_THREADS=1 MYODYN_BENCH_DIR=$dir cargo bench -p myodyn-io --bench tables -- --noplot 2>&1 | grep -E "^read/|time:"
python3 scripts/bench_tables.py time "$dir"
echo "by turns (myodyn in crates/myodyn-io/examples/readtime.rs, 2 threads):"
cargo build --release --quiet -p myodyn-io --example readtime
python3 scripts/bench_tables.py interleave "$dir"
