#!/usr/bin/env bash
# The synthetic 20-subject study of tests/study.rs run by a real SLURM: a one-node cluster on
# this machine (Debian's slurm-wlm and munge: apt-get install -y slurm-wlm munge), the study
# submitted as a job array of 4 shards, gathered by a job that depends on the array, and the
# gathered study compared with the unsharded one (study.csv and study_parameters.csv identical).
# Run as root (it starts munged, slurmctld and slurmd, and stops them at the end). Not in CI: it
# needs the daemons and takes about a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
cargo build --release --quiet
cargo test --release --quiet --test study a_synthetic > /dev/null   # makes the study's data
study_dir=$root/target/tmp/study/elbow20
bin=$root/target/release/myodyn

work=$(mktemp -d /tmp/myodyn_slurm.XXXX)
host=$(hostname)
mkdir -p "$work"/{spool/ctld,spool/d,logs}
cat > "$work/slurm.conf" <<EOF
ClusterName=myodyn
SlurmctldHost=$host
AuthType=auth/munge
SlurmUser=root
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/logs/slurmctld.log
SlurmdLogFile=$work/logs/slurmd.log
ReturnToService=2
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf
[ -s /etc/munge/munge.key ] || mungekey --create --force
mkdir -p /run/munge && chown root /run/munge /etc/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chown root /etc/munge/munge.key
munged --force
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
cleanup() {
  scancel --user=root 2>/dev/null || true
  kill "$(cat "$work/slurmd.pid" 2>/dev/null)" "$(cat "$work/slurmctld.pid" 2>/dev/null)" 2>/dev/null || true
  pkill munged 2>/dev/null || true
}
trap cleanup EXIT
for _ in $(seq 30); do sinfo -h -o %T 2>/dev/null | grep -q idle && break; sleep 1; done
sinfo

# The same study, into a folder of its own, by the array.
sed 's#output = "study_out"#output = "slurm_out"#' "$study_dir/study.toml" > "$study_dir/slurm.toml"
rm -rf "$study_dir/slurm_out"
cat > "$work/study.sbatch" <<EOF
#!/bin/bash
#SBATCH --job-name=myodyn-study
#SBATCH --array=0-3
#SBATCH --cpus-per-task=1
#SBATCH --output=$work/logs/study_%A_%a.out
$bin study $study_dir/slurm.toml --shard \${SLURM_ARRAY_TASK_ID}/4 --jobs \${SLURM_CPUS_PER_TASK}
EOF
cat > "$work/gather.sbatch" <<EOF
#!/bin/bash
#SBATCH --job-name=myodyn-gather
#SBATCH --output=$work/logs/gather_%j.out
$bin study $study_dir/slurm.toml --gather
EOF
started=$(date +%s.%N)
array=$(sbatch --parsable "$work/study.sbatch")
gather=$(sbatch --parsable --dependency=afterok:"$array" "$work/gather.sbatch")
echo "submitted array $array (4 shards) and gather $gather"
while squeue -h -j "$array,$gather" 2>/dev/null | grep -q .; do sleep 1; done
finished=$(date +%s.%N)
cat "$work"/logs/study_*.out "$work"/logs/gather_*.out
sacct -j "$array,$gather" -n -o JobID,State,ExitCode 2>/dev/null || true
# The unsharded study, for the comparison.
[ -f "$study_dir/study_out/study.csv" ] || $bin study "$study_dir/study.toml" > /dev/null
cmp "$study_dir/slurm_out/study.csv" "$study_dir/study_out/study.csv"
cmp "$study_dir/slurm_out/study_parameters.csv" "$study_dir/study_out/study_parameters.csv"
echo "SLURM array + gather: $(echo "$finished - $started" | bc) s; study.csv and study_parameters.csv identical to the unsharded study"
