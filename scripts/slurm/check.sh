#!/usr/bin/env bash
# Runs scripts/slurm/sweep.sbatch on a real single-node Slurm: Debian's
# slurm-wlm and munge (scripts/deps.sh installs them if missing), started
# here in the foreground (munged, slurmctld -D, slurmd -D) with a throwaway
# configuration under a temporary folder. It
#
#   1. submits a 4-run sweep (button-press LGC, seeds 1-4, 5 iterations) as
#      a 2-task array and waits for both tasks;
#   2. checks the shards' index files: 4 runs, each completed once;
#   3. submits the same sweep again into a new folder, preempts task 1 with
#      `scancel --batch --signal=TERM` once its first run has a checkpoint,
#      and checks that the task requeued itself and its next start resumed
#      that run (action "resume", outcome "completed"), with all 4 runs
#      completed at the end.
#
#   bash scripts/slurm/check.sh [CRTO_BINARY]   # default: a release build
#
# SLURM_CHECK_PORTS (default "16817 16818") are slurmctld's and slurmd's
# ports on this host. Exit status 0 when every check passes, 1 when one
# fails. When munged, slurmctld or slurmd cannot start here, it prints why
# (their logs) and exits 3.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD

bash scripts/deps.sh slurm-wlm munge

crto=${1:-}
if [ -z "$crto" ]; then
  cargo build --release --quiet
  crto="${CARGO_TARGET_DIR:-target}/release/crto"
fi
crto=$(realpath "$crto")

work=$(mktemp -d /tmp/crto-slurm.XXXXXX)
chmod 711 "$work" # munged wants its socket's folders searchable
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

fail() {
  echo "slurm-check: FAILED: $*" >&2
  exit 1
}

# --- munge -----------------------------------------------------------------
mkdir -p "$work/munge" && chmod 711 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
socket="$work/munge/munge.socket"
munged --foreground --force --key-file="$work/munge/munge.key" --socket="$socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
  --seed-file="$work/munge/munged.seed" >"$work/munge/foreground.log" 2>&1 &
pids+=($!)

# --- slurm -----------------------------------------------------------------
read -r ctld_port slurmd_port <<<"${SLURM_CHECK_PORTS:-16817 16818}"
host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool" "$work/log"
cat >"$work/slurm.conf" <<CONF
ClusterName=crto-check
SlurmctldHost=$host
SlurmUser=$(id -un)
SlurmdUser=root
AuthType=auth/munge
# cred_expire: how long a requeued job waits before it may start again
# (default 120 s; its old credential must expire first).
AuthInfo=socket=$socket,cred_expire=10
CredType=cred/munge
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
JobRequeue=1
KillWait=30
MinJobAge=600
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"

# In the foreground (-D), each logs to its file and to stderr, kept here.
slurmctld -D -i -f "$SLURM_CONF" >"$work/log/slurmctld.stderr" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.stderr" 2>&1 &
pids+=($!)

up=""
why="did not come up within 60 s"
for _ in $(seq 60); do
  if timeout 5 sinfo -h -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed|allocated)'; then
    up=1
    break
  fi
  dead=()
  for i in 0 1 2; do
    kill -0 "${pids[$i]}" 2>/dev/null || dead+=("$(echo munged slurmctld slurmd | cut -d' ' -f$((i + 1)))")
  done
  if ((${#dead[@]})); then
    why="could not start: ${dead[*]} exited"
    break
  fi
  sleep 1
done
if [ -z "$up" ]; then
  echo "slurm-check: the single-node Slurm $why (ports $ctld_port, $slurmd_port)." >&2
  for log in "$work/munge/foreground.log" "$work/log/slurmctld.stderr" "$work/log/slurmd.stderr"; do
    echo "--- the last lines of $log" >&2
    grep -v ": debug" "$log" 2>/dev/null | tail -8 >&2 || echo "(none)" >&2
  done
  exit 3
fi
echo "slurm-check: Slurm is up: $(sinfo -h -o '%N %c CPUs %T')" >&2

# --- 1. the array script, a 4-run sweep ---------------------------------------
sweep_args=(workflows/button-press-lgc.toml --set seed=1,2,3,4 --set lqr.iterations=5)

submit() {
  local out=$1
  sbatch --parsable --array=1-2 --cpus-per-task=1 --time=10:00 \
    --output="$work/slurm-%A_%a.out" --chdir="$repo" --export=ALL,CRTO="$crto" \
    scripts/slurm/sweep.sbatch "${sweep_args[@]}" --out "$out"
}

wait_done() {
  local job=$1 limit=$2
  for _ in $(seq "$limit"); do
    [ -z "$(squeue -h -j "$job" -o '%i' 2>/dev/null)" ] && return 0
    sleep 1
  done
  squeue -j "$job" >&2
  fail "job $job still queued or running after ${limit} s"
}

completed_once() {
  local out=$1
  python3 - "$out" <<'PY'
import json, sys, glob
lines = [json.loads(l) for f in sorted(glob.glob(sys.argv[1] + "/index-shard-*.jsonl")) for l in open(f)]
last = {}
for l in lines:
    last[l["id"]] = l
ids = sorted(last)
assert len(ids) == 4, f"{len(ids)} runs in the index: {ids}"
for i in ids:
    assert last[i]["outcome"] == "completed", f"{i}: {last[i]}"
print(" ".join(f"{i}={last[i]['action']}" for i in ids))
PY
}

first="$work/sweep-1"
job=$(submit "$first")
echo "slurm-check: submitted array job $job (2 tasks, 4 runs)" >&2
t_submit=$SECONDS
wait_done "$job" 300
echo "slurm-check: the array finished in $((SECONDS - t_submit)) s" >&2
summary=$(completed_once "$first") || fail "the index of $first: see above"
echo "slurm-check: ok: 4 runs completed: $summary" >&2

# --- 2. preemption: TERM, requeue, resume -------------------------------------
second="$work/sweep-2"
job=$(submit "$second")
echo "slurm-check: submitted array job $job; preempting task 1 at its first checkpoint" >&2
checkpoint=""
for _ in $(seq 300); do
  checkpoint=$(find "$second" -path '*seed=1*' -name 'iter-*' -path '*checkpoint*' 2>/dev/null | head -1 || true)
  [ -n "$checkpoint" ] && break
  sleep 0.2
done
[ -n "$checkpoint" ] || fail "no checkpoint of the seed-1 run appeared"
# --batch: the batch shell only, as --signal=B:TERM@120 does at the time limit.
scancel --batch --signal=TERM "${job}_1"
t_term=$SECONDS
requeued=""
for _ in $(seq 120); do
  if grep -q "requeueing task 1" "$work/slurm-${job}_1.out" 2>/dev/null; then
    requeued=1
    break
  fi
  sleep 1
done
[ -n "$requeued" ] || { cat "$work/slurm-${job}_1.out" >&2; fail "task 1 did not requeue itself"; }
echo "slurm-check: task 1 stopped on SIGTERM and requeued itself" >&2
wait_done "$job" 600
echo "slurm-check: the requeued task finished $((SECONDS - t_term)) s after the TERM" >&2
python3 - "$second" <<'PY' || fail "the resumed index of $second: see above"
import json, sys, glob
lines = [json.loads(l) for f in sorted(glob.glob(sys.argv[1] + "/index-shard-1-of-2.jsonl")) for l in open(f)]
seed1 = [l for l in lines if "seed=1" in l["id"]]
assert [l["outcome"] for l in seed1][:1] == ["interrupted"], f"seed 1 first ended {seed1[:1]}"
assert any(l["action"] == "resume" and l["outcome"] == "completed" for l in seed1), f"seed 1: {seed1}"
print("slurm-check: seed 1:", ", ".join(f"{l['action']} -> {l['outcome']}" for l in seed1), file=sys.stderr)
PY
summary=$(completed_once "$second") || fail "the index of $second: see above"
echo "slurm-check: ok: after the requeue, 4 runs completed: $summary" >&2
echo "slurm-check: all checks passed" >&2
