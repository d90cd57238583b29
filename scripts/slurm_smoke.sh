#!/usr/bin/env bash
# The README's Slurm recipe, run for real on this machine: install Slurm and MUNGE from
# Debian (slurm-wlm, munge) if they are missing, start a single-node cluster on localhost
# (munged, slurmctld and slurmd, with a generated MUNGE key if there is none), submit the
# README's job array over a small grid with sbatch, wait, merge the shards with
# `feeddiag library merge`, and check the merged file byte for byte against a one-process
# build of the same grid. Exit 0 when the bytes agree, 1 when they do not, 2 on a setup
# failure. Needs root (apt-get, the daemons). Everything it starts, it stops.
#
#   scripts/slurm_smoke.sh            # uses target/release/feeddiag (built if missing)
#   FEEDDIAG_BIN=/path/to/feeddiag SHARDS=4 scripts/slurm_smoke.sh
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${FEEDDIAG_BIN:-$ROOT/target/release/feeddiag}
SHARDS=${SHARDS:-4}
started=$(date +%s)

fail() { KEEP=1; echo "slurm_smoke: $*" >&2; exit 2; }
[ "$(id -u)" = 0 ] || fail "needs root (apt-get and the Slurm daemons)"
if [ ! -x "$BIN" ]; then
  cargo build --release --manifest-path "$ROOT/Cargo.toml" --bin feeddiag
fi

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq slurm-wlm munge >/dev/null
fi

WORK=$(mktemp -d /tmp/slurm-smoke.XXXXXX)
chmod 755 "$WORK"
KEEP=
cleanup() {
  # Stop only the daemons this script started, by their pid files.
  for f in "$WORK/slurmd.pid" "$WORK/slurmctld.pid" "$WORK/munge/munged.pid"; do
    if [ -s "$f" ]; then
      pid=$(cat "$f")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    else
      echo "slurm_smoke: no pid file $f" >&2
    fi
  done
  [ -n "${KEEP:-}" ] || rm -rf "$WORK"
}
trap cleanup EXIT

# --- MUNGE: a key, and a daemon of our own on its own socket -------------------------
mkdir -p /etc/munge
if [ ! -s /etc/munge/munge.key ]; then
  if command -v mungekey >/dev/null; then mungekey --create --keyfile=/etc/munge/munge.key
  else dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none; fi
fi
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
install -d -o munge -g munge -m 0755 "$WORK/munge"
SOCK="$WORK/munge/munge.socket.2"
runuser -u munge -- /usr/sbin/munged --socket="$SOCK" --pid-file="$WORK/munge/munged.pid" \
  --log-file="$WORK/munge/munged.log" --seed-file="$WORK/munge/munged.seed" \
  || fail "munged did not start (see $WORK/munge/munged.log)"
for _ in $(seq 50); do [ -S "$SOCK" ] && break; sleep 0.1; done
munge --socket="$SOCK" -n | unmunge --socket="$SOCK" >/dev/null || fail "munge round trip failed"

# --- Slurm: one node, this machine ---------------------------------------------------
HOST=$(hostname -s)
CPUS=$(nproc)
mkdir -p "$WORK/state" "$WORK/spool"
cat > "$WORK/slurm.conf" <<EOF
ClusterName=smoke
SlurmctldHost=$HOST
SlurmctldPort=${SLURMCTLD_PORT:-6917}
SlurmdPort=${SLURMD_PORT:-6918}
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$SOCK
CredType=cred/munge
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
NodeName=$HOST CPUs=$CPUS State=UNKNOWN
PartitionName=smoke Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$WORK/slurm.conf"
slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start (see $WORK/slurmctld.log)"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start (see $WORK/slurmd.log)"
for _ in $(seq 100); do
  state=$(sinfo -h -n "$HOST" -o %t 2>/dev/null || true)
  case "$state" in idle*|mix*|alloc*) break ;; esac
  sleep 0.2
done
case "${state:-}" in idle*|mix*|alloc*) ;; *) fail "node $HOST is '${state:-unknown}' (see $WORK/slurmd.log)";; esac

# --- A small grid (8 cells, 16 points, a short resonance sweep) ----------------------
cp "$ROOT/signatures/liu2023/machine.toml" "$WORK/machine.toml"
cat > "$WORK/grid.toml" <<'EOF'
machine = "machine.toml"
[simulation]
settle_s = 0.1
duration_s = 0.5
sample_rate_hz = 10000
rtol = 1e-6
[defects]
shapes = ["none", "rectangle"]
depths_mm = [0.01]
lengths_mm = [2.0, 4.0, 6.0]
widths_mm = [3.0]
[operating]
speeds_rad_s = [16.0, 20.0]
excitations_hz = [100.0, 120.0]
forces_n = [50.0]
[noise]
snr_db = 30
seed = 7
[resonances]
from_hz = 420
to_hz = 460
step_hz = 20
EOF

# --- The README's job array -----------------------------------------------------------
mkdir -p "$WORK/shards"
cat > "$WORK/job.sh" <<EOF
#!/bin/bash
#SBATCH --array=1-$SHARDS --cpus-per-task=1 --output=$WORK/job-%A_%a.out
"$BIN" library build "$WORK/grid.toml" --shard \${SLURM_ARRAY_TASK_ID}/$SHARDS --threads 1 --resume \\
  -o "$WORK/shards/part-\${SLURM_ARRAY_TASK_ID}.jsonl" --quiet
EOF
job=$(sbatch --parsable --wait "$WORK/job.sh") || {
  cat "$WORK"/job-*.out >&2 2>/dev/null || true
  fail "the job array failed (sbatch --wait)"
}
"$BIN" library merge "$WORK"/shards/part-*.jsonl -o "$WORK/merged.jsonl" >/dev/null
"$BIN" library build "$WORK/grid.toml" -o "$WORK/single.jsonl" --threads 1 --quiet

elapsed=$(( $(date +%s) - started ))
if cmp -s "$WORK/merged.jsonl" "$WORK/single.jsonl"; then
  echo "slurm_smoke: job $job, $SHARDS shards merged = one-process build, $(wc -c < "$WORK/single.jsonl") bytes, $(($(wc -l < "$WORK/single.jsonl") - 1)) entries; ${elapsed} s"
  exit 0
fi
KEEP=1
echo "slurm_smoke: merged shards differ from the one-process build (kept in $WORK)" >&2
cmp "$WORK/merged.jsonl" "$WORK/single.jsonl" >&2 || true
exit 1
