#!/bin/bash
# One island run on a Slurm allocation: the coordinator (`ridega run`) in the batch step, one
# `ridega-worker` per task started with srun on the allocation's nodes, joined over Zenoh (build
# both binaries with `--features zenoh`).
#
#   sbatch [--ntasks=W] [--nodes=M] [--time=...] configs/slurm-islands.sbatch CONFIG OUT [ridega run options]...
#
#   sbatch --ntasks=8 --nodes=4 configs/slurm-islands.sbatch configs/paper-islands.toml results/isl-1 \
#       --seed 1 --set islands.count=8
#
# W = --ntasks is islands.workers (at most islands.count, the config's rule). Options after
# OUT go to `ridega run` as they are (--seed, --set KEY=VALUE, --force); the script adds the transport:
# islands.transport=zenoh, islands.spawn=external, islands.workers=W, islands.listen=tcp/0.0.0.0:PORT.
# The result files are byte-identical to the same config run anywhere else (`islands.workers = 0`
# in one process included): where the islands run does not enter them.
#
# Environment (sbatch passes the submitter's environment on: --export=ALL is the default):
#   RIDEGA         the ridega binary (default: `ridega` on PATH)
#   RIDEGA_WORKER  the ridega-worker binary (default: the one next to RIDEGA, else on PATH); it must
#                  run on every node of the allocation (a shared file system, or installed on each)
#   RIDEGA_PORT    the TCP port the coordinator listens on (default 20000 + job id mod 10000); it must
#                  be free on the first node and reachable from the others
#   RIDEGA_JOIN_TIMEOUT  seconds the coordinator waits for the workers (default 300: srun may wait
#                  for the step's resources)
#
# Where things run. The batch script runs on the first node of the allocation, so the coordinator
# listens there, on every interface (0.0.0.0), and the workers connect to that node by its name:
# the first host of SLURM_JOB_NODELIST (`scontrol show hostnames`). A cluster whose node names do not
# resolve to an address the other nodes can reach (a separate management network) needs
# RIDEGA_HOST=<address> instead. The coordinator mostly waits (it sends the islands, applies the
# migrations, writes a checkpoint per epoch), so it gets no CPU of its own: the batch step holds none
# of the job's CPUs against steps, and the srun step takes all W tasks' CPUs.
#
# The secret. Workers prove they know the run's secret, a 32-hex-digit key the coordinator writes
# to OUT/secret (mode 0600, removed when the run ends). This script gives the workers that file
# (--secret-file OUT/secret): OUT is on the shared file system that Slurm jobs see everywhere
# anyway (the submit directory's), the file is readable by its owner only, and the key never
# enters an environment, a command line, or a Slurm message (srun sends a step's environment to
# every slurmd in its launch request, in the clear unless Slurm's own TLS is set up: munge
# authenticates Slurm's messages, it does not encrypt them). So the script waits for OUT/secret before it starts the workers. On a cluster
# with no shared file system, generate the key here and hand it over in the environment instead,
# accepting that it travels in srun's launch messages:
#     umask 077; key=$(mktemp); od -An -N16 -tx1 /dev/urandom | tr -d ' \n' >"$key"
#     ... ridega run ... --set islands.secret_file="$key"
#     RIDEGA_SECRET=$(cat "$key") srun ... "$RIDEGA_WORKER" --connect ...   (no --secret-file)
# Either way Zenoh's traffic itself is authenticated, not encrypted (TLS: islands.zenoh_config).
#
# The end. The coordinator tells the workers to shut down; they exit 0 and the srun step ends. A
# worker lost on the way (its node failed, its link was cut) has its islands re-sent to the others;
# the run fails only when no worker has been ready for islands.join_timeout. The job's exit status is
# the coordinator's (0 done, 1 failed, 2 bad input, 130 stopped by scancel: checkpoint.bin kept).
#
#SBATCH --job-name=ridega-islands
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --output=ridega-islands-%j.out
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: sbatch [--ntasks=W] configs/slurm-islands.sbatch CONFIG OUT [ridega run options]..." >&2
    exit 2
fi
CONFIG=$1
OUT=$2
shift 2
: "${SLURM_JOB_ID:?not in a Slurm job: submit this script with sbatch}"
RIDEGA=${RIDEGA:-$(command -v ridega || echo ridega)}
if [ -z "${RIDEGA_WORKER:-}" ]; then
    RIDEGA_WORKER=$(dirname -- "$RIDEGA")/ridega-worker
    [ -x "$RIDEGA_WORKER" ] || RIDEGA_WORKER=ridega-worker
fi
WORKERS=${SLURM_NTASKS:-1}
PORT=${RIDEGA_PORT:-$((20000 + SLURM_JOB_ID % 10000))}
HOST=${RIDEGA_HOST:-$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)}
JOIN_TIMEOUT=${RIDEGA_JOIN_TIMEOUT:-300}
case $PORT in
    '' | *[!0-9]*)
        echo "ridega-islands: RIDEGA_PORT=$PORT: not a TCP port number" >&2
        exit 2
        ;;
esac
echo "ridega-islands: job $SLURM_JOB_ID, coordinator on $(hostname -s) (tcp/$HOST:$PORT), $WORKERS worker(s) on $SLURM_JOB_NODELIST"
# The coordinator's stderr (the joins, the losses) goes to the job's output.
# CONFIG and OUT joined to their options by `=`: a path that starts with `-` stays a value.
"$RIDEGA" run --config="$CONFIG" --out="$OUT" --quiet "$@" \
    --set islands.transport=zenoh --set islands.spawn=external --set "islands.workers=$WORKERS" \
    --set "islands.listen=tcp/0.0.0.0:$PORT" --set "islands.join_timeout=$JOIN_TIMEOUT" &
coordinator=$!

# Stop the workers when this script is cancelled or the coordinator ends before them.
workers=""
stop_workers() {
    [ -n "$workers" ] || return 0
    kill -TERM "$workers" 2>/dev/null || true
}
# scancel: Slurm signals every process of the job; the coordinator stops at its last epoch (exit
# 130, resumable) and the job exits with its status.
on_signal() {
    stop_workers
    kill -TERM "$coordinator" 2>/dev/null || true
    local rc=0
    wait "$coordinator" || rc=$?
    exit "$rc"
}
trap on_signal TERM INT

# Start the workers once the coordinator has written OUT/secret and listens (a worker started
# before that retries every 0.5 s for its --join-timeout). `ss` where installed, else a bare TCP
# connection (which the coordinator drops).
listening() {
    if command -v ss >/dev/null 2>&1; then
        ss -Hltn "sport = :$PORT" 2>/dev/null | grep -q .
    else
        (exec 3<>"/dev/tcp/127.0.0.1/$PORT") 2>/dev/null
    fi
}
until [ -s "$OUT/secret" ] && listening; do
    if ! kill -0 "$coordinator" 2>/dev/null; then
        rc=0
        wait "$coordinator" || rc=$?
        echo "ridega-islands: the coordinator exited ($rc) before it listened on port $PORT" >&2
        exit "$rc"
    fi
    sleep 0.2
done

# One worker per task, on whatever nodes Slurm places them. --kill-on-bad-exit=0: one worker failing
# does not stop the others (the coordinator re-sends its islands). A worker evaluates on rayon's
# threads, as many as the node has cores unless RAYON_NUM_THREADS says otherwise (and a node need
# not bind a task to its CPUs): so one per CPU of its task (results do not depend on it).
RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-${SLURM_CPUS_PER_TASK:-1}} \
    srun --ntasks="$WORKERS" --cpus-per-task="${SLURM_CPUS_PER_TASK:-1}" --kill-on-bad-exit=0 \
        "$RIDEGA_WORKER" --connect "tcp/$HOST:$PORT" --secret-file "$OUT/secret" --join-timeout 120 &
workers=$!

rc=0
wait "$coordinator" || rc=$?
# The workers exit on the coordinator's shutdown; give them a moment, then stop the step (a worker
# cut off from the coordinator would otherwise wait 30 s for it to come back).
for _ in $(seq 50); do
    kill -0 "$workers" 2>/dev/null || break
    sleep 0.2
done
stop_workers
wait "$workers" 2>/dev/null || true
echo "ridega-islands: the coordinator exited with $rc"
exit "$rc"
