#!/usr/bin/env bash
# Screenshots of each report type in headless Chromium (Debian: apt-get install -y chromium),
# into docs/: the EMG-driven run with strides (gait), static optimisation (arm26), the
# calibration (the seven-muscle elbow, the README's), the stability study, static optimisation
# with EMG (gait), the nine-combination page (Vilimek) and mode emg (the gait C3D).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/myodyn
$bin run configs/gait_lowerlimb.toml > /dev/null
$bin run configs/arm26_elbow_so.toml > /dev/null
$bin simulate configs/vilimek_elbow.toml -o runs/vilimek_sim > /dev/null
$bin calibrate configs/vilimek_elbow.toml > /dev/null 2>&1
$bin stability -o runs/stability > /dev/null
$bin run configs/gait_lowerlimb_so.toml > /dev/null
$bin run configs/vilimek_elbow_so.toml > /dev/null
$bin run configs/gait_c3d_emg.toml > /dev/null
shot() { # $1 page, $2 png, $3 height
  chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$(mktemp -d)" --hide-scrollbars --window-size=1200,"$3" \
    --screenshot="$2" "file://$PWD/$1" > /dev/null 2>&1
}
shot runs/gait_lowerlimb/report.html docs/report_emg_driven.png 2600
shot runs/arm26_elbow_so/report.html docs/report_static_optimization.png 1600
shot runs/gait_lowerlimb_so/report.html docs/report_static_optimization_emg.png 2400
shot runs/vilimek_elbow_so/report.html docs/report_combinations.png 2600
shot runs/vilimek_elbow/report.html docs/report_screenshot.png 1500
shot runs/stability/stability.html docs/report_stability.png 1500
shot runs/gait_c3d_emg/report.html docs/report_emg.png 1800
ls -la docs/*.png
