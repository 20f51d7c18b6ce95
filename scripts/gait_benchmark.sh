#!/usr/bin/env bash
# The gait prediction benchmark (docs/VALIDATION.md): calibrate configs/gait_lowerlimb.toml on
# walk36 19–29 s and run81 0–20 s, predict walk45 and run81 after 20 s, and compare with the
# uncalibrated subject and with CEINMS-RT's own calibrated subject (imported, CEINMS's model
# choices) on the same trials and the same data handling. Writes runs/gait_benchmark/table.md.
# Then the model comparison on the calibration trials (scripts/gait_models.py: every variant
# calibrated with a 4-fold blocked cross-validation; runs/gait_benchmark/models.md).
# Run from the repository root:  bash scripts/gait_benchmark.sh     (about 22 min on 2 cores;
# QUICK=1 leaves out the model comparison's two elastic-tendon variants: about 11 min)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/myodyn
out=runs/gait_benchmark
mkdir -p "$out"
config() { # $1 name, $2 subject file (relative to configs/), $3 output folder, $4 tendon line
  sed -e "s#^file = \"subjects/gait2392_right_leg.toml\"#file = \"$2\"#" \
      -e "s#^dir = \"../runs/gait_lowerlimb\"#dir = \"../$3\"#" \
      -e "s|^tendon = \"rigid\"|${4:-tendon = \"rigid\"}|" \
      configs/gait_lowerlimb.toml > "configs/.benchmark_$1.toml"
}
trap 'rm -f configs/.benchmark_*.toml' EXIT
# 1. myodyn calibrated (writes the calibration and validation runs).
config calibrated "subjects/gait2392_right_leg.toml" "$out/calibrated"
$bin calibrate configs/.benchmark_calibrated.toml | tee "$out/calibrate.txt"
# 1b. The same calibration with gait2392's elastic tendons, quasi-static (frame by frame) and
#     with fibre dynamics.
config quasi_static "subjects/gait2392_right_leg.toml" "$out/calibrated_quasi_static" "tendon = \"quasi_static\""
$bin calibrate configs/.benchmark_quasi_static.toml > "$out/calibrate_quasi_static.txt"
config elastic "subjects/gait2392_right_leg.toml" "$out/calibrated_elastic" "tendon = \"elastic\""
$bin calibrate configs/.benchmark_elastic.toml > "$out/calibrate_elastic.txt"
# 2. myodyn uncalibrated: gait2392's own parameters.
config uncalibrated "subjects/gait2392_right_leg.toml" "$out/uncalibrated"
$bin run configs/.benchmark_uncalibrated.toml > "$out/uncalibrated.txt"
# 3. CEINMS-RT's calibrated subject, imported with CEINMS's model choices and its
#    calibration's electromechanical delay (EMD 0.1 s, ceinms_calibration_setup.xml).
$bin import-ceinms data/gait_lowerlimb/subject_calibrated.xml --delay 0.1 \
  -o "configs/.benchmark_ceinms_subject.toml"
config ceinms ".benchmark_ceinms_subject.toml" "$out/ceinms"
# CEINMS's recursive activation has no first-order time constants: the calibration's entries for
# them (unused by `run`, but checked against the subject) are left out.
python3 - configs/.benchmark_ceinms.toml <<'PY'
import re, sys
path = sys.argv[1]
text = open(path).read()
text = re.sub(r'\[\[calibration\.parameter\]\]\nname = "(de)?activation_time_constant_s"\nbounds = \[[^\]]*\]\n', "", text)
open(path, "w").write(text)
PY
$bin run configs/.benchmark_ceinms.toml > "$out/ceinms.txt"
cp configs/.benchmark_ceinms_subject.toml "$out/ceinms_calibrated_subject.toml"
$bin compare "myodyn calibrated=$out/calibrated" \
  "myodyn calibrated, quasi-static elastic tendons=$out/calibrated_quasi_static" \
  "myodyn calibrated, dynamic elastic tendons=$out/calibrated_elastic" \
  "myodyn uncalibrated=$out/uncalibrated" \
  "CEINMS-RT calibrated=$out/ceinms" -o "$out/table.md"
cat "$out/table.md"
# 4. Which model the calibration trials choose (docs/VALIDATION.md).
python3 scripts/gait_models.py ${QUICK:+--quick}
