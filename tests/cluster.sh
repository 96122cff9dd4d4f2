#!/usr/bin/env bash
# The README's sharded sweeps, run as written: a Slurm job array on a one-node cluster started
# here (munge, slurmctld, slurmd on loopback, their state in WORK), and GNU parallel. Each
# merged sweep is compared with the unsharded sweep, row for row (sorted by index: an
# unsharded runs.csv is in order of completion).
#
#   tests/cluster.sh slurm|parallel FCR_BIN_DIR WORK
#
# Exit 77 with a line `SKIP: why` where it cannot run (not root, a program missing, the
# cluster does not start); 0 when the merged rows equal the unsharded ones.
set -euo pipefail
what=$1 bin=$2 work=$3
repo="$(cd "$(dirname "$0")/.." && pwd)"
skip() { echo "SKIP: $*"; exit 77; }

mkdir -p "$work"
cd "$work"
ln -sfn "$repo/scenarios" scenarios
ln -sfn "$repo/vehicles" vehicles
export PATH="$bin:$PATH"

# The README's code block after `$1`, without its ``` fences.
readme_block() {
  awk -v key="$1" 'index($0, key) {found=1; next} found && /^```/ {if (inside) exit; inside=1; next} inside {print}' "$repo/README.md"
}

compare() {
  # $1: the merged directory.
  fcr sweep scenarios/sweep_cf_pole.toml --out whole >/dev/null 2>&1
  if cmp -s <(sort whole/runs.csv) <(sort "$1/runs.csv"); then
    echo "IDENTICAL: $(($(wc -l < whole/runs.csv) - 1)) rows"
  else
    echo "DIFFERENT: the merged rows are not the unsharded sweep's"
    diff <(sort whole/runs.csv) <(sort "$1/runs.csv") | head -5
    exit 1
  fi
}

case "$what" in
parallel)
  command -v parallel >/dev/null || skip "GNU parallel is not installed (apt-get install parallel)"
  block="$(readme_block 'With GNU parallel')"
  [ -n "$block" ] || { echo "the README has no GNU parallel block"; exit 1; }
  echo "$block"
  bash -euo pipefail -c "$block" </dev/null >/dev/null 2>parallel.err || { cat parallel.err; exit 1; }
  compare sweep_cf_pole
  ;;
slurm)
  [ "$(id -u)" = 0 ] || skip "a one-node Slurm needs root here"
  for c in sbatch sinfo slurmctld slurmd munged munge unmunge runuser; do
    command -v "$c" >/dev/null || skip "$c is not installed (apt-get install slurm-wlm munge)"
  done
  state="$work/slurm"
  mkdir -p "$state/spool" "$state/state" "$state/log"
  pids=()
  cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    for f in "$state/slurmd.pid" "$state/slurmctld.pid"; do
      [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
    done
  }
  trap cleanup EXIT
  # munge: started here unless it already answers.
  if ! (munge -n | unmunge) >/dev/null 2>&1; then
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge: /run/munge /var/log/munge /var/lib/munge /etc/munge
    [ -f /etc/munge/munge.key ] || skip "no /etc/munge/munge.key"
    runuser -u munge -- munged --force || skip "munged does not start"
    for _ in $(seq 1 20); do [ -s /run/munge/munged.pid ] && break; sleep 0.2; done
    pids+=("$(cat /run/munge/munged.pid)")
    (munge -n | unmunge) >/dev/null 2>&1 || skip "munge does not authenticate"
  fi
  host="$(hostname -s)"
  node="$(slurmd -C | head -1) NodeAddr=127.0.0.1"
  conf="$state/slurm.conf"
  cat > "$conf" <<EOF
ClusterName=fcrtest
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
MpiDefault=none
StateSaveLocation=$state/state
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
$node
PartitionName=fcr Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$conf"
  slurmctld -f "$conf" || skip "slurmctld does not start (see $state/log)"
  slurmd -f "$conf" || skip "slurmd does not start (see $state/log)"
  for _ in $(seq 1 60); do
    [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ] && break
    sleep 0.5
  done
  [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ] || skip "the node does not come up: $(sinfo -h 2>&1 | head -1)"
  block="$(readme_block 'As a Slurm job array')"
  [ -n "$block" ] || { echo "the README has no Slurm block"; exit 1; }
  echo "$block"
  # The job script is the block's #SBATCH and command lines as written; the merge is its
  # `# afterwards:` line.
  { echo '#!/bin/bash'; echo "#SBATCH --output=$work/slurm-%A_%a.out"
    echo "$block" | grep -v '^# afterwards:'; } > job.sh
  sbatch --wait -D "$work" job.sh
  merge="$(echo "$block" | sed -n 's/^# afterwards: //p')"
  bash -euo pipefail -c "$merge" >/dev/null
  compare sweep_cf_pole
  ;;
*)
  echo "usage: $0 slurm|parallel FCR_BIN_DIR WORK"; exit 2 ;;
esac
