#!/usr/bin/env bash
# A one-node Slurm cluster for ridega's tests: Debian's packages, no systemd, bound to 127.0.0.1,
# everything (config, state, spool, logs, munge key and socket) under one folder DIR.
#
#   cluster.sh install            apt-get the packages unless slurmctld, slurmd, sbatch, munged are on PATH
#   cluster.sh start DIR          start munged, slurmctld, slurmd for DIR; waits until the node is idle;
#                                 prints `export SLURM_CONF=DIR/slurm.conf` on stdout (all else on stderr):
#                                 eval "$(tests/slurm/cluster.sh start /tmp/c)"
#   cluster.sh stop DIR           cancel every job, stop the daemons, keep DIR (logs) for inspection
#                                 (a later start on the same DIR keeps its state: job ids go on)
#   cluster.sh status DIR         sinfo and squeue
#
# Environment: RIDEGA_SLURMCTLD_PORT (default 16817), RIDEGA_SLURMD_PORT (default 16818),
# RIDEGA_SLURM_START_TIMEOUT (seconds, default 60), RIDEGA_SLURM_SCHED_PARAMS (SchedulerParameters;
# empty for Slurm's defaults). Needs root: the daemons and munged (--force) run as root.
set -euo pipefail
umask 022

PKGS=(slurmctld slurmd slurm-client munge)
CTLD_PORT=${RIDEGA_SLURMCTLD_PORT:-16817}
SLURMD_PORT=${RIDEGA_SLURMD_PORT:-16818}
START_TIMEOUT=${RIDEGA_SLURM_START_TIMEOUT:-60}
# Schedule on every event and at least every second (Slurm's defaults batch scheduling up to 3 s and
# test all pending jobs once a minute): on this machine submit -> start drops from 0.4-1.5 s to
# 0.4-0.9 s.
SCHED_PARAMS=${RIDEGA_SLURM_SCHED_PARAMS-batch_sched_delay=0,sched_min_interval=0,sched_interval=1,bf_interval=1}

say() { echo "cluster.sh: $*" >&2; }
die() { say "error: $*"; exit 1; }

usage() {
    sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//' >&2
    exit 2
}

have_all() {
    local b
    for b in slurmctld slurmd sbatch munged; do
        command -v "$b" >/dev/null 2>&1 || PATH=$PATH:/usr/sbin:/sbin command -v "$b" >/dev/null 2>&1 || return 1
    done
}

cmd_install() {
    if have_all; then
        say "slurmctld, slurmd, sbatch and munged already installed"
        return 0
    fi
    [ "$(id -u)" = 0 ] || die "install needs root"
    export DEBIAN_FRONTEND=noninteractive
    local apt=(apt-get install -y --no-install-recommends -o Dpkg::Options::=--force-confold "${PKGS[@]}")
    if ! "${apt[@]}" >&2; then
        say "install failed; running apt-get update and trying again"
        apt-get update >&2
        "${apt[@]}" >&2
    fi
    have_all || die "packages installed but slurmctld/slurmd/sbatch/munged not found on PATH"
    # The packages may have started daemons of their own (not without systemd, but on a machine
    # with it they would): they use the default ports and /run/munge, so they do not clash.
}

# ---- paths for DIR -------------------------------------------------------------------------------

set_paths() {
    [ -n "${1:-}" ] || usage
    DIR=$(realpath -m -- "$1")
    CONF=$DIR/slurm.conf
    RUN=$DIR/run
    LOG=$DIR/log
    MUNGE_DIR=$DIR/munge
    KEY=$MUNGE_DIR/munge.key
    # A unix socket path is at most 107 bytes, and slurmd's spool holds sockets named
    # <node>_<jobid>.<stepid> (up to ~50 bytes): a DIR longer than 40 bytes gets its spool and munge
    # socket in /tmp/ridega-slurm-<hash of DIR> instead (DIR/spool is then a symlink to it).
    SHORT=""
    SPOOL=$DIR/spool
    MUNGE_SOCKET=$MUNGE_DIR/munge.socket.2
    if [ ${#DIR} -gt 40 ]; then
        SHORT=/tmp/ridega-slurm-$(printf %s "$DIR" | md5sum | cut -c1-12)
        SPOOL=$SHORT/spool
        MUNGE_SOCKET=$SHORT/munge.socket.2
    fi
}

alive() { # alive PID: the process exists and is not a zombie (this machine's pid 1 reaps late)
    local stat
    kill -0 "$1" 2>/dev/null || return 1
    stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
    stat=${stat##*) }
    [ "${stat%% *}" != Z ]
}

pid_of() { # pid_of NAME -> pid on stdout if NAME's pid file names a live process
    local f=$RUN/$1.pid p
    [ -s "$f" ] || return 1
    p=$(tr -dc 0-9 <"$f")
    [ -n "$p" ] && alive "$p" || return 1
    echo "$p"
}

tail_logs() {
    local f
    for f in "$LOG"/munged.log "$LOG"/slurmctld.log "$LOG"/slurmd.log "$LOG"/*.stderr; do
        [ -s "$f" ] || continue
        echo "----- tail of $f" >&2
        tail -n 25 "$f" >&2
    done
}

port_busy() { # is something listening on TCP port $1?
    if command -v ss >/dev/null 2>&1; then
        ss -Hltn "sport = :$1" 2>/dev/null | grep -q .
    else
        (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
    fi
}

write_conf() {
    local host node_line
    host=$(hostname -s)
    # slurmd -C prints "NodeName=<host> CPUs=.. Boards=.. SocketsPerBoard=.. CoresPerSocket=..
    # ThreadsPerCore=.. RealMemory=.." and an UpTime line.
    node_line=$(slurmd -C 2>/dev/null | grep '^NodeName=' | head -n 1) ||
        die "slurmd -C failed (is slurmd installed?)"
    node_line=$(sed -E "s/^NodeName=[^ ]+//" <<<"$node_line")
    mkdir -p "$DIR"/state "$SPOOL" "$RUN" "$LOG"
    [ "$SPOOL" = "$DIR/spool" ] || ln -sfn "$SPOOL" "$DIR/spool"
    : >"$DIR/plugstack.conf" # no SPANK plugins from /etc/slurm
    cat >"$CONF" <<EOF
# Written by tests/slurm/cluster.sh for a one-node test cluster bound to 127.0.0.1.
ClusterName=ridega-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$SPOOL
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
PlugStackConfig=$DIR/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
${SCHED_PARAMS:+SchedulerParameters=$SCHED_PARAMS}
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
SlurmctldTimeout=10
SlurmdTimeout=10
MessageTimeout=10
InactiveLimit=0
KillWait=5
MinJobAge=10
Waittime=0
NodeName=$host NodeAddr=127.0.0.1 NodeHostname=$host$node_line State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munged() {
    if pid_of munged >/dev/null; then return 0; fi
    mkdir -p "$MUNGE_DIR" "$(dirname "$MUNGE_SOCKET")"
    chmod 0700 "$MUNGE_DIR"
    chmod 0755 "$(dirname "$MUNGE_SOCKET")"
    if [ ! -s "$KEY" ]; then
        if command -v mungekey >/dev/null 2>&1 || [ -x /usr/sbin/mungekey ]; then
            PATH=$PATH:/usr/sbin mungekey --create --keyfile="$KEY" >&2
        else
            dd if=/dev/urandom of="$KEY" bs=1024 count=1 status=none
        fi
    fi
    # munged refuses a key that is not owned by its user or is readable by others.
    chown "$(id -u):$(id -g)" "$KEY"
    chmod 0600 "$KEY"
    rm -f "$MUNGE_SOCKET" "$MUNGE_SOCKET.lock"
    PATH=$PATH:/usr/sbin munged --force --key-file="$KEY" --socket="$MUNGE_SOCKET" \
        --pid-file="$RUN/munged.pid" --log-file="$LOG/munged.log" \
        --seed-file="$MUNGE_DIR/munged.seed" </dev/null >>"$LOG/munged.stderr" 2>&1 ||
        { tail_logs; die "munged did not start"; }
    for _ in $(seq 50); do
        if munge -n -S "$MUNGE_SOCKET" 2>/dev/null | unmunge -S "$MUNGE_SOCKET" >/dev/null 2>&1; then
            return 0
        fi
        sleep 0.1
    done
    tail_logs
    die "munged does not answer on $MUNGE_SOCKET"
}

cmd_start() {
    set_paths "$@"
    [ "$(id -u)" = 0 ] || die "start needs root (slurmd runs jobs, munged and the daemons run as root)"
    have_all || die "Slurm is not installed: run '$0 install' first"
    export PATH=$PATH:/usr/sbin:/sbin
    export SLURM_CONF=$CONF
    # A caller inside a Slurm job must not hand its job's variables to the daemons.
    unset SLURM_JOB_ID SLURM_JOBID SLURM_ARRAY_JOB_ID SLURM_ARRAY_TASK_ID

    local was_running=0
    if pid_of slurmctld >/dev/null && pid_of slurmd >/dev/null; then
        say "cluster of $DIR already running"
        was_running=1
    else
        local p
        for p in "$CTLD_PORT" "$SLURMD_PORT"; do
            if port_busy "$p" && ! pid_of slurmctld >/dev/null && ! pid_of slurmd >/dev/null; then
                die "TCP port $p is in use (another Slurm?): set RIDEGA_SLURMCTLD_PORT/RIDEGA_SLURMD_PORT"
            fi
        done
        mkdir -p "$DIR"
        write_conf
        start_munged
        if ! pid_of slurmctld >/dev/null; then
            slurmctld -f "$CONF" </dev/null >>"$LOG/slurmctld.stderr" 2>&1 ||
                { tail_logs; cmd_stop_quiet; die "slurmctld did not start"; }
        fi
        if ! pid_of slurmd >/dev/null; then
            slurmd -f "$CONF" -N "$(hostname -s)" </dev/null >>"$LOG/slurmd.stderr" 2>&1 ||
                { tail_logs; cmd_stop_quiet; die "slurmd did not start"; }
        fi
    fi

    # A fresh node registers as idle; a running cluster, or one that recovered jobs from its state,
    # may be mixed, allocated or completing. A trailing '*' (not responding) or down/drain are not up.
    local deadline=$((SECONDS + START_TIMEOUT)) state="" up=""
    while [ $SECONDS -lt $deadline ]; do
        state=$(sinfo -h -o %T 2>/dev/null | head -n 1 || true)
        case "$state" in
        idle) up=1 ;;
        mixed | allocated | completing) up=1 ;;
        esac
        [ -n "$up" ] && break
        sleep 0.2
    done
    if [ -z "$up" ]; then
        say "the cluster of $DIR did not come up within ${START_TIMEOUT} s (node state: '${state:-no answer}')"
        sinfo -N -l >&2 2>&1 || true
        scontrol show node >&2 2>&1 || true
        tail_logs
        if [ $was_running = 0 ]; then
            cmd_stop_quiet
            die "cluster did not come up (stopped again); logs are in $LOG"
        fi
        die "cluster does not answer (left running: '$0 stop $DIR' stops it); logs are in $LOG"
    fi
    say "cluster ridega-test up: node $(hostname -s), partition test, controller 127.0.0.1:$CTLD_PORT"
    echo "export SLURM_CONF=$CONF"
}

wait_gone() { # wait_gone SECONDS PID...: wait until every PID has exited
    local limit=$1 t=0 p alive_list
    shift
    while :; do
        alive_list=""
        for p in "$@"; do alive "$p" && alive_list="$alive_list $p"; done
        [ -z "$alive_list" ] && return 0
        [ $t -ge $((limit * 10)) ] && return 1
        sleep 0.1
        t=$((t + 1))
    done
}

# Processes left by this cluster's slurmd when it could not clean up (slurmstepd and the jobs'
# processes): their environment has SLURM_CONF=$CONF, and the jobs' also a SLURM_JOB_ID. The caller
# (which may have exported the same SLURM_CONF) and its ancestors are never listed.
cluster_leftovers() {
    local c p comm envs keep=" " q=$$
    while [ -n "$q" ] && [ "$q" -gt 1 ] 2>/dev/null; do
        keep="$keep$q "
        q=$(awk '/^PPid:/ { print $2 }' "/proc/$q/status" 2>/dev/null || true)
    done
    for c in /proc/[0-9]*/comm; do
        p=${c#/proc/}
        p=${p%/comm}
        case "$keep" in *" $p "*) continue ;; esac
        read -r comm <"$c" 2>/dev/null || continue
        envs=$({ tr '\0' '\n' <"/proc/$p/environ"; } 2>/dev/null) || continue
        grep -qxF "SLURM_CONF=$CONF" <<<"$envs" || continue
        case "$comm" in
        slurmstepd*) echo "$p" ;;
        *) grep -q '^SLURM_JOB_ID=' <<<"$envs" && alive "$p" && echo "$p" ;;
        esac
    done
    return 0
}

stop_daemon() { # stop_daemon NAME: SIGTERM, then SIGKILL after 20 s
    local p
    p=$(pid_of "$1") || return 0
    kill -TERM "$p" 2>/dev/null || true
    if ! wait_gone 20 "$p"; then
        say "$1 ($p) did not exit on SIGTERM within 20 s: SIGKILL"
        kill -KILL "$p" 2>/dev/null || true
        wait_gone 5 "$p" || say "$1 ($p) still alive"
    fi
}

cmd_stop_quiet() {
    export PATH=$PATH:/usr/sbin:/sbin
    export SLURM_CONF=$CONF
    if pid_of slurmctld >/dev/null; then
        local ids
        ids=$(squeue -h -o %F 2>/dev/null | sort -u || true)
        if [ -n "$ids" ]; then
            # shellcheck disable=SC2086
            scancel $ids 2>/dev/null || true
            local t
            for t in $(seq 30); do
                [ -z "$(squeue -h -o %i 2>/dev/null || true)" ] && break
                sleep 0.5
            done
        fi
    fi
    stop_daemon slurmd
    stop_daemon slurmctld
    local left
    left=$(cluster_leftovers || true)
    if [ -n "$left" ]; then
        say "killing leftover processes of this cluster's jobs:" "${left//$'\n'/ }"
        # shellcheck disable=SC2086
        kill -KILL $left 2>/dev/null || true
    fi
    stop_daemon munged
    rm -f "$MUNGE_SOCKET" "$MUNGE_SOCKET.lock"
    if [ -n "$SHORT" ] && [ -d "$SHORT" ]; then
        rm -rf "$SHORT"
        rm -f "$DIR/spool"
    fi
}

cmd_stop() {
    set_paths "$@"
    [ -d "$DIR" ] || { say "no cluster folder $DIR: nothing to stop"; return 0; }
    cmd_stop_quiet
    say "cluster of $DIR stopped; logs in $LOG"
}

cmd_status() {
    set_paths "$@"
    export PATH=$PATH:/usr/sbin:/sbin
    export SLURM_CONF=$CONF
    local n
    for n in munged slurmctld slurmd; do
        if p=$(pid_of $n); then echo "$n: running (pid $p)"; else echo "$n: not running"; fi
    done
    if pid_of slurmctld >/dev/null; then
        sinfo
        squeue
    fi
}

case "${1:-}" in
install) cmd_install ;;
start) shift; cmd_start "$@" ;;
stop) shift; cmd_stop "$@" ;;
status) shift; cmd_status "$@" ;;
*) usage ;;
esac
