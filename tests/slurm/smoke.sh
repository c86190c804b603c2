#!/usr/bin/env bash
# Smoke test of tests/slurm/cluster.sh: start a cluster under DIR (default /tmp/slurm-smoke), run a
# job, a throttled array with an afterok job, cancel and requeue a task, resubmit a task, requeue on
# a (simulated) node failure, print the measured latencies, stop. Exits 1 on the first failed check.
#   tests/slurm/smoke.sh [DIR]
# shellcheck disable=SC2016 # the job scripts are single-quoted on purpose
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
DIR=$(realpath -m -- "${1:-/tmp/slurm-smoke}")
rm -rf "$DIR"
mkdir -p "$DIR"
OUT=$DIR/jobs
mkdir -p "$OUT"

now() { date +%s.%N; }
dt() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
fail() {
    echo "smoke: FAILED: $*" >&2
    "$HERE/cluster.sh" stop "$DIR" || true
    exit 1
}
check() { # check DESCRIPTION COMMAND...
    if "${@:2}"; then echo "smoke: ok: $1"; else fail "$1"; fi
}
wait_gone() { # wait_gone ID [SECONDS]: until squeue no longer lists job (or array) ID
    local limit=${2:-60} t0=$SECONDS
    while [ -n "$(squeue -h -j "$1" 2>/dev/null || true)" ]; do
        [ $((SECONDS - t0)) -lt "$limit" ] || fail "job $1 still in the queue after $limit s"
        sleep 0.1
    done
}
state_of() { scontrol -o show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1 | cut -d= -f2; }

t=$(now)
eval "$("$HERE/cluster.sh" start "$DIR/cluster")"
echo "smoke: cluster up in $(dt "$t" "$(now)") s"
trap '"$HERE/cluster.sh" stop "$DIR/cluster" || true' EXIT

# 1. One job: submit -> start latency, output.
t0=$(now)
j1=$(sbatch --parsable -o "$OUT/single-%j.txt" --wrap 'date +%s.%N; hostname; sleep 2')
check "sbatch --parsable prints a bare job id ($j1)" grep -qxE '[0-9]+' <<<"$j1"
# 2. Array 1-4, 2 at a time, and a job that depends on it.
t1=$(now)
ja=$(sbatch --parsable --array=1-4%2 --cpus-per-task=1 -o "$OUT/out-%A_%a.txt" \
    --wrap 'date +%s.%N; echo $SLURM_ARRAY_TASK_ID $SLURM_ARRAY_TASK_MIN $SLURM_ARRAY_TASK_COUNT $SLURM_CPUS_PER_TASK; env | grep ^SLURM | sort > '"$OUT"'/env-$SLURM_ARRAY_TASK_ID.txt; sleep 3; date +%s.%N')
check "sbatch --parsable --array prints the array's job id ($ja)" grep -qxE '[0-9]+' <<<"$ja"
jm=$(sbatch --parsable --dependency=afterok:"$ja" -o "$OUT/merge-%j.txt" --wrap 'date +%s.%N; echo merged')
wait_gone "$j1"
wait_gone "$ja"
t_arr=$(now)
wait_gone "$jm"
check "single job ran" grep -qx "$(hostname -s)" "$OUT/single-$j1.txt"
for k in 1 2 3 4; do
    check "array task $k printed 'ID MIN COUNT CPUS'" grep -qx "$k 1 4 1" "$OUT/out-${ja}_$k.txt"
done
check "afterok job ran after the array" grep -qx merged "$OUT/merge-$jm.txt"
first_start=$(head -n 1 "$OUT/single-$j1.txt")
echo "smoke: submit -> start of a single job: $(dt "$t0" "$first_start") s"
last_end=$(for k in 1 2 3 4; do tail -n 1 "$OUT/out-${ja}_$k.txt"; done | sort -n | tail -n 1)
echo "smoke: array 1-4%2 of 3 s tasks (beside a 2 s job): submit -> last task end $(dt "$t1" "$last_end") s (ideal 8 s: the 2 s job holds a core at first), -> gone from squeue $(dt "$t1" "$t_arr") s"
echo "smoke: last task end -> afterok job start: $(dt "$last_end" "$(head -n 1 "$OUT/merge-$jm.txt")") s"
echo "smoke: SLURM_* of array task 3:"
sed 's/^/    /' "$OUT/env-3.txt"

# 3. Cancel a running task, requeue it (it keeps its job id and array variables).
jc=$(sbatch --parsable --array=1-2 -o "$OUT/cx-%A_%a.txt" --open-mode=append \
    --wrap 'echo start $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_MIN/$SLURM_ARRAY_TASK_COUNT restart=${SLURM_RESTART_COUNT:-0}; sleep 4; echo end')
for _ in $(seq 100); do [ "$(state_of "${jc}_2")" = RUNNING ] && break; sleep 0.1; done
scancel "${jc}_2"
for _ in $(seq 50); do [ "$(state_of "${jc}_2")" = CANCELLED ] && break; sleep 0.1; done
check "scancel ${jc}_2 cancels that task only" [ "$(state_of "${jc}_2")" = CANCELLED ]
check "task 1 still running" [ "$(state_of "${jc}_1")" = RUNNING ]
scontrol requeue "${jc}_2"
check "scontrol requeue of a cancelled task makes it pending" [ "$(state_of "${jc}_2")" = PENDING ]
# A requeued job is not eligible for about 2 minutes (BeginTime); make it eligible now.
scontrol update JobId="${jc}_2" StartTime=now
wait_gone "$jc"
check "requeued task ran again with SLURM_RESTART_COUNT=1" grep -qx 'start 2/1/2 restart=1' "$OUT/cx-${jc}_2.txt"

# 4. Resubmit one task as a new array of one: its MIN/MAX are K and COUNT is 1.
jr=$(sbatch --parsable --array=2 -o "$OUT/rs-%A_%a.txt" --wrap 'echo $SLURM_ARRAY_TASK_ID $SLURM_ARRAY_TASK_MIN $SLURM_ARRAY_TASK_COUNT')
wait_gone "$jr"
check "sbatch --array=2 gives ID=2 MIN=2 COUNT=1" grep -qx '2 2 1' "$OUT/rs-${jr}_2.txt"

# 5. --requeue: a node failure requeues the running job.
jq=$(sbatch --parsable --requeue -o "$OUT/rq-%j.txt" --open-mode=append --wrap 'echo start restart=${SLURM_RESTART_COUNT:-0}; sleep 3; echo end')
for _ in $(seq 100); do [ "$(state_of "$jq")" = RUNNING ] && break; sleep 0.1; done
scontrol update NodeName="$(hostname -s)" State=DOWN Reason=smoke-node-failure
for _ in $(seq 50); do [ "$(state_of "$jq")" = PENDING ] && break; sleep 0.1; done
check "--requeue job back to PENDING after the node went down" [ "$(state_of "$jq")" = PENDING ]
scontrol update NodeName="$(hostname -s)" State=RESUME 2>/dev/null || true # ReturnToService=2 may have done it
scontrol update JobId="$jq" StartTime=now
wait_gone "$jq"
check "requeued job ran to the end" grep -qx 'end' <(tail -n 1 "$OUT/rq-$jq.txt")
check "requeued job saw SLURM_RESTART_COUNT=1" grep -qx 'start restart=1' "$OUT/rq-$jq.txt"

trap - EXIT
t=$(now)
"$HERE/cluster.sh" stop "$DIR/cluster"
echo "smoke: cluster stopped in $(dt "$t" "$(now)") s"
echo "smoke: all checks passed"
