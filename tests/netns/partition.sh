#!/usr/bin/env bash
# Network partition test of the Zenoh island transport (build feature `zenoh`), with real network
# namespaces: the coordinator and one worker in namespace C, a second worker in namespace W, C and
# W joined by a veth pair (10.213.X.1/30 in C, .2 in W; X, the names and the pair unique to this
# run). The coordinator listens on tcp/0.0.0.0:7447 of C (a fresh namespace: no port can clash);
# the worker of C joins over C's loopback, the worker of W over the veth. Once both have joined and
# the first epoch is done (checkpoint.bin), and 1 s more, the remote worker is disturbed:
#
#   cut     `ip link set <veth of C> down`: no FIN, no RST, nothing; only Zenoh's lease (3 s) can tell
#   heal    cut, then once the loss is reported the link goes up again: the remote worker's session
#           reconnects and it joins again (a new slot), and at the end it gets the shutdown (exit 0)
#   kill    SIGKILL of the remote worker (its kernel closes the TCP connection)
#   freeze  SIGSTOP of the remote worker (the connection stays up; the lease expires)
#
# The coordinator must report "worker K lost" for the remote worker's slot K and finish with
# result.json, generations.csv, epochs.csv and migrations.csv byte-identical to the same config run
# in-process (islands.workers = 0), timing.json's workers_lost >= 1, no <out>/secret left, and the
# local worker exiting 0 on the shutdown. The detection time, from the disturbance (the moment
# `ip link set` or `kill` returned) to the arrival of the coordinator's stderr line (both bash's
# EPOCHREALTIME; the line is stamped as it is read from a pipe), is printed per run, and at the end
# one line per mode on stdout:
#   partition: MODE detected in S.SSS [S.SSS ...] s (...)
#
#   tests/netns/partition.sh [--mode MODE[,MODE...]] [--repeat N] [--work DIR] RIDEGA RIDEGA_WORKER
#
# RIDEGA and RIDEGA_WORKER: binaries built with `--features zenoh`. --mode: default cut; several run
# one after another (one reference run for all). --repeat N: every mode N times. --work DIR keeps
# everything in DIR (default: a temporary folder, removed unless the test fails). Namespaces, veths
# and every process this script started are removed on any exit (trap). Exit 0: passed; 1: failed;
# 77: skipped, cannot run here (not root, no `ip`, namespaces or veths refused), with the reason on
# the last line of stderr (`partition: SKIP: ...`).
set -euo pipefail
export LC_ALL=C

say() { echo "partition: $*" >&2; }
skip() { say "SKIP: $*"; exit 77; }
fail() { say "FAILED: $*"; FAILED=1; exit 1; }

MODES=cut REPEAT=1 WORK="" FAILED=0
while [ $# -gt 0 ]; do
    case "$1" in
    --mode) MODES=$2; shift 2 ;;
    --repeat) REPEAT=$2; shift 2 ;;
    --work) WORK=$2; shift 2 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --*) echo "partition.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
    esac
done
[ $# -eq 2 ] || { echo "usage: partition.sh [--mode cut|heal|kill|freeze[,...]] [--repeat N] [--work DIR] RIDEGA RIDEGA_WORKER" >&2; exit 2; }
IFS=, read -r -a MODE_LIST <<<"$MODES"
for m in "${MODE_LIST[@]}"; do
    case "$m" in cut | heal | kill | freeze) ;; *) echo "partition.sh: --mode cut|heal|kill|freeze, not $m" >&2; exit 2 ;; esac
done
RIDEGA=$(realpath -- "$1")
WORKER=$(realpath -- "$2")
[ -x "$RIDEGA" ] || fail "$RIDEGA is not an executable"
[ -x "$WORKER" ] || fail "$WORKER is not an executable"
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
[ -n "${EPOCHREALTIME:-}" ] || fail "bash $BASH_VERSION has no EPOCHREALTIME (bash 5 needed)"

# ---- can this machine do it? ---------------------------------------------------------------------
[ "$(id -u)" = 0 ] || skip "not root (network namespaces need CAP_SYS_ADMIN and CAP_NET_ADMIN)"
export PATH=$PATH:/usr/sbin:/sbin
command -v ip >/dev/null 2>&1 || skip "no \`ip\` (iproute2) on PATH"
command -v ss >/dev/null 2>&1 || skip "no \`ss\` (iproute2) on PATH"

# Unique names: a namespace name is free-form, an interface name at most 15 bytes.
TAG=$(printf '%06x' $(((RANDOM << 9 ^ RANDOM ^ $$) & 0xffffff)))
NSC=ridega-part-$TAG-c
NSW=ridega-part-$TAG-w
VC=rgc$TAG
VW=rgw$TAG
NET=10.213.$((16#${TAG:0:2}))
ADDR_C=$NET.1
ADDR_W=$NET.2
PORT=7447
PIDS=()
FROZEN=()
MADE_NS=()

cleanup() {
    local rc=$? p ns
    set +e
    for p in "${FROZEN[@]}"; do kill -CONT "$p" 2>/dev/null; done
    for p in "${PIDS[@]}"; do kill -KILL "$p" 2>/dev/null; done
    for ns in "${MADE_NS[@]}"; do
        # Anything still in our namespaces was started by this script.
        for p in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$p" 2>/dev/null; done
    done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
    # The veth pair goes with its namespaces.
    for ns in "${MADE_NS[@]}"; do ip netns del "$ns" 2>/dev/null; done
    if [ -n "$WORK" ] && [ -d "$WORK" ]; then
        if [ -z "$KEEP" ] && { [ "$rc" = 0 ] || [ "$rc" = 77 ]; }; then
            rm -rf "$WORK"
        elif [ "$rc" != 0 ] && [ "$rc" != 77 ]; then
            say "work folder kept: $WORK"
        fi
    fi
    exit "$rc"
}
KEEP=$WORK
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

if [ -z "$WORK" ]; then
    WORK=$(mktemp -d "${TMPDIR:-/tmp}/ridega-partition-XXXXXX")
else
    mkdir -p "$WORK"
    WORK=$(realpath -- "$WORK")
fi

for ns in "$NSC" "$NSW"; do
    [ ! -e "/run/netns/$ns" ] || fail "namespace $ns exists already (a name clash: run again)"
done
err=$(ip netns add "$NSC" 2>&1) || skip "ip netns add refused: $err"
MADE_NS+=("$NSC")
err=$(ip netns add "$NSW" 2>&1) || skip "ip netns add refused: $err"
MADE_NS+=("$NSW")
err=$(ip link add "$VC" netns "$NSC" type veth peer name "$VW" netns "$NSW" 2>&1) ||
    skip "ip link add ... type veth refused: $err"
err=$(ip netns exec "$NSC" true 2>&1) || skip "ip netns exec refused: $err"
ip -n "$NSC" link set lo up &&
    ip -n "$NSW" link set lo up &&
    ip -n "$NSC" addr add "$ADDR_C/30" dev "$VC" &&
    ip -n "$NSW" addr add "$ADDR_W/30" dev "$VW" &&
    ip -n "$NSC" link set "$VC" up &&
    ip -n "$NSW" link set "$VW" up ||
    fail "could not configure the veth pair $VC/$VW"
# The pair is up when both ends are operationally UP (`state UP`, a few ms after `ip link set up`).
veth_up() {
    ip -n "$NSC" -o link show "$VC" | grep -q 'state UP' &&
        ip -n "$NSW" -o link show "$VW" | grep -q 'state UP'
}
# But after a down/up a first TCP connection took up to 0.4 s more here: so the pair counts as up
# only when a TCP connection from W to C's port is answered (refused, while nothing listens), and
# the next run starts on a link that works.
tcp_answered() {
    local e
    e=$(ip netns exec "$NSW" timeout 1 bash -c "exec 3<>/dev/tcp/$ADDR_C/$PORT" 2>&1) && return 0
    [[ $e == *"Connection refused"* ]]
}
wait_veth() {
    local _
    for _ in $(seq 100); do
        veth_up && tcp_answered && return 0
        sleep 0.05
    done
    fail "the veth pair $VC/$VW does not carry a TCP connection 5 s after \`ip link set up\`: $(ip -n "$NSC" -o link show "$VC")"
}
wait_veth
say "namespaces $NSC ($VC $ADDR_C, coordinator + worker over loopback) and $NSW ($VW $ADDR_W, worker over the veth)"

# ---- the run ------------------------------------------------------------------------------------
# The paper-islands case, smaller and without the convergence stop: 4 islands of 40, 800 epochs of
# 5 generations, so the run is well under way at the disturbance (1 s after the first epoch) and
# far from its end when the lease (3 s) runs out, with seconds left for a healed worker to join
# again. Since the kernel's speed-up an epoch takes about 7 ms on the two workers of this 2-core
# machine (200 epochs ran in 1.4 s in one process and ended 0.5 s after the loss, before a heal
# could rejoin), so 800 epochs: about 6 s in one process, 5-6 s of run left after the loss.
SETS=(
    --set simulation.dt=5e-4 --set simulation.window=0.5
    --set ga.population=40 --set ga.max_generations=4000 --set ga.window=0
    --set islands.interval=5 --set islands.count=4
)
ZENOH=(
    --set islands.transport=zenoh --set islands.spawn=external --set islands.workers=2
    --set "islands.listen=tcp/0.0.0.0:$PORT" --set islands.join_timeout=30
)
FILES=(result.json generations.csv epochs.csv migrations.csv)

# Every line of stdin, prefixed with bash's EPOCHREALTIME on arrival.
stamp() { local l; while IFS= read -r l; do printf '%s %s\n' "$EPOCHREALTIME" "$l"; done; }

# Seconds from $1 to $2 (EPOCHREALTIME values), 3 decimals.
seconds() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", b - a }'; }

wait_for() { # wait_for SECONDS DESCRIPTION COMMAND...: poll every 20 ms
    local limit=$1 what=$2 t0=$EPOCHREALTIME
    shift 2
    until "$@"; do
        if awk -v a="$t0" -v b="$EPOCHREALTIME" -v l="$limit" 'BEGIN { exit !(b - a > l) }'; then
            return 1
        fi
        sleep 0.02
    done
}

alive() { # alive PID: running and not a zombie (a child of this shell stays one until waited for)
    local stat
    stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
    stat=${stat##*) }
    [ "${stat%% *}" != Z ]
}

t=$EPOCHREALTIME
REF=$WORK/reference
(cd "$ROOT" && "$RIDEGA" run --config configs/paper-islands.toml --quiet --out "$REF" \
    "${SETS[@]}" --set islands.workers=0) >"$WORK/reference.log" 2>&1 ||
    fail "the in-process reference run failed: $(cat "$WORK/reference.log")"
say "in-process reference run: $(seconds "$t" "$EPOCHREALTIME") s"

DT="" RUNS=0
one_run() { # one_run MODE: one disturbed run; sets DT to its detection time
    local mode=$1 n
    RUNS=$((RUNS + 1))
    n=$RUNS-$mode
    local out=$WORK/run-$n coord wl wr
    local log=$WORK/coordinator-$n.err
    mkdir -p "$out"
    out=$out/out
    : >"$log"
    local t_start=$EPOCHREALTIME
    (cd "$ROOT" && exec ip netns exec "$NSC" "$RIDEGA" run --config configs/paper-islands.toml --quiet \
        --out "$out" "${SETS[@]}" "${ZENOH[@]}") \
        >"$WORK/coordinator-$n.out" 2> >(stamp >"$log") &
    coord=$!
    PIDS+=("$coord")
    secret_or_gone() { [ -s "$out/secret" ] || ! alive "$coord"; }
    wait_for 20 "the secret" secret_or_gone && [ -s "$out/secret" ] ||
        fail "run $n: the coordinator wrote no $out/secret: $(cat "$log")"
    # The workers start once the coordinator listens (a worker started before it retries every
    # 0.5 s for its --join-timeout; ridega-worker before commit ccab180 gave up at once).
    listening() { ip netns exec "$NSC" ss -Hltn "sport = :$PORT" | grep -q .; }
    wait_for 20 "the listener" listening ||
        fail "run $n: the coordinator does not listen on port $PORT 20 s after writing its secret: $(cat "$log")"
    ip netns exec "$NSC" "$WORKER" --connect "tcp/127.0.0.1:$PORT" --secret-file "$out/secret" \
        --join-timeout 20 </dev/null >"$WORK/worker-local-$n.out" 2>"$WORK/worker-local-$n.err" &
    wl=$!
    PIDS+=("$wl")
    ip netns exec "$NSW" "$WORKER" --connect "tcp/$ADDR_C:$PORT" --secret-file "$out/secret" \
        --join-timeout 20 </dev/null >"$WORK/worker-remote-$n.out" 2>"$WORK/worker-remote-$n.err" &
    wr=$!
    PIDS+=("$wr")
    # The remote worker's slot: the coordinator names each joined worker's pid.
    local slot=""
    joined_remote() {
        slot=$(sed -nE "s/^[0-9.]+ ridega: worker ([0-9]+) joined \(.*, pid $wr\)$/\1/p" "$log" | head -n 1)
        [ -n "$slot" ]
    }
    wait_for 30 "the remote worker's join" joined_remote ||
        fail "run $n: the remote worker (pid $wr) did not join within 30 s; coordinator: $(cat "$log"); worker: $(cat "$WORK/worker-remote-$n.err")"
    wait_for 30 "both joins" test "$(grep -c ' ridega: worker [0-9]* joined' "$log")" -ge 2 ||
        fail "run $n: the local worker did not join: $(cat "$log")"
    # The first epoch is done (both workers have answered) when the first checkpoint is written.
    wait_for 60 "the first checkpoint" test -s "$out/checkpoint.bin" ||
        fail "run $n: no checkpoint within 60 s: $(cat "$log")"
    local t_run=$EPOCHREALTIME
    sleep 1
    alive "$coord" || fail "run $n: the coordinator ended before the disturbance: $(cat "$log")"
    case "$mode" in
    cut | heal) ip -n "$NSC" link set "$VC" down ;;
    kill) kill -KILL "$wr" ;;
    freeze) kill -STOP "$wr"; FROZEN+=("$wr") ;;
    esac
    local t_cut=$EPOCHREALTIME
    # Reaped at once, quietly (bash would report the SIGKILL on stderr when it reaps it later).
    if [ "$mode" = kill ]; then { wait "$wr"; } 2>/dev/null || true; fi
    say "run $n: $mode of worker $slot (pid $wr) $(seconds "$t_start" "$t_cut") s after the start, $(seconds "$t_run" "$t_cut") s after the first checkpoint"
    local lost_line=""
    lost() {
        lost_line=$(grep -E "^[0-9.]+ ridega: worker [0-9]+ lost" "$log" | head -n 1)
        [ -n "$lost_line" ]
    }
    wait_for 30 "the loss" lost || {
        alive "$coord" || fail "run $n: the coordinator ended without reporting the loss: $(cat "$log")"
        fail "run $n: no 'worker K lost' within 30 s of the $mode: $(cat "$log")"
    }
    local t_lost=${lost_line%% *} text=${lost_line#* }
    [[ $text == "ridega: worker $slot lost"* ]] ||
        fail "run $n: the lost worker is not the remote one (slot $slot): $text"
    DT=$(seconds "$t_cut" "$t_lost")
    local rejoin=""
    if [ "$mode" = heal ]; then
        # The link back: the remote worker's session reconnects and it joins again.
        ip -n "$NSC" link set "$VC" up
        local t_up=$EPOCHREALTIME
        rejoined() {
            rejoin=$(grep -E "^[0-9.]+ ridega: worker [0-9]+ joined \(.*, pid $wr\)$" "$log" | sed -n 2p)
            [ -n "$rejoin" ]
        }
        wait_for 30 "the rejoin" rejoined || {
            alive "$coord" || fail "run $n: the run ended before the remote worker joined again (a slower machine than this script assumes?): $(cat "$log")"
            fail "run $n: the remote worker did not join again within 30 s of the link coming back: $(cat "$log")"
        }
        say "run $n: link up again; the remote worker joined again $(seconds "$t_up" "${rejoin%% *}") s later (${rejoin#* })"
    fi
    # The run goes on with the local worker (and the rejoined one).
    local rc=0
    wait "$coord" || rc=$?
    [ "$rc" = 0 ] || fail "run $n: the coordinator exited with $rc: $(cat "$log")"
    local f
    for f in "${FILES[@]}"; do
        cmp -s "$REF/$f" "$out/$f" || fail "run $n: $f differs from the in-process run (diff $REF/$f $out/$f)"
    done
    local wlost
    wlost=$(grep -oE '"workers_lost": *[0-9]+' "$out/timing.json" | grep -oE '[0-9]+$' || true)
    [ -n "$wlost" ] && [ "$wlost" -ge 1 ] ||
        fail "run $n: timing.json has workers_lost = '${wlost}', expected >= 1: $(cat "$out/timing.json")"
    [ ! -e "$out/secret" ] || fail "run $n: $out/secret is still there after the run"
    # The local worker was told to shut down: it exits 0 by itself.
    rc=0
    gone() { ! alive "$wl"; }
    wait_for 10 "the local worker's exit" gone || fail "run $n: the local worker (pid $wl) is still running 10 s after the run"
    wait "$wl" || rc=$?
    [ "$rc" = 0 ] || fail "run $n: the local worker exited with $rc: $(cat "$WORK/worker-local-$n.err")"
    if [ "$mode" = heal ]; then
        # Back in the run, it was told to shut down too.
        gone() { ! alive "$wr"; }
        wait_for 10 "the remote worker's exit" gone || fail "run $n: the rejoined remote worker (pid $wr) is still running 10 s after the run"
        rc=0
        wait "$wr" || rc=$?
        [ "$rc" = 0 ] || fail "run $n: the rejoined remote worker exited with $rc: $(cat "$WORK/worker-remote-$n.err")"
        local wjoined
        wjoined=$(grep -oE '"workers_joined": *[0-9]+' "$out/timing.json" | grep -oE '[0-9]+$' || true)
        [ -n "$wjoined" ] && [ "$wjoined" -ge 3 ] ||
            fail "run $n: timing.json has workers_joined = '${wjoined}', expected >= 3 (two joins and the rejoin)"
    else
        # It cannot hear the shutdown (cut), is dead (kill) or stopped (freeze).
        if [ "$mode" = freeze ]; then kill -CONT "$wr" 2>/dev/null || true; fi
        kill -KILL "$wr" 2>/dev/null || true
        wait "$wr" 2>/dev/null || true
        if [ "$mode" = cut ]; then
            ip -n "$NSC" link set "$VC" up
            wait_veth
        fi
    fi
    say "run $n: $mode detected in $DT s ($text); run took $(seconds "$t_start" "$EPOCHREALTIME") s; ${FILES[*]} byte-identical to the in-process run; workers_lost = $wlost"
}

SUMMARY=()
for mode in "${MODE_LIST[@]}"; do
    TIMES=()
    for _ in $(seq "$REPEAT"); do
        one_run "$mode"
        TIMES+=("$DT")
    done
    SUMMARY+=("partition: $mode detected in ${TIMES[*]} s (from the $mode to the coordinator's 'worker K lost' line; $REPEAT run(s))")
done
printf '%s\n' "${SUMMARY[@]}"
