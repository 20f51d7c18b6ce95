#!/usr/bin/env bash
# The 20-subject synthetic study (tests/study.rs makes its data: 20 simulated elbows with gains
# of their own), calibrated and run with 1 and 2 runs at a time, three times each: wall time and
# peak RSS (docs/PERFORMANCE.md).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
cargo test --release --quiet --test study a_synthetic > /dev/null
study=target/tmp/study/elbow20/study.toml
for jobs in 1 2; do
  for k in 1 2 3; do
    /usr/bin/time -f "jobs $jobs run $k: %e s wall, %M KB peak RSS" \
      target/release/myodyn study "$study" --force --jobs "$jobs" > /dev/null
  done
done
