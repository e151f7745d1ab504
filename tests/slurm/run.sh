#!/usr/bin/env bash
# A real single-node Slurm test of `whirl submit` (run by `make slurm-test`, and so by CI).
#
# As root, in a container without systemd: installs slurm-wlm and munge from Debian's packages
# if they are missing, starts munged, slurmctld and slurmd directly, with a configuration, keys,
# sockets, state and logs of their own in a temporary folder (nothing in /etc is changed), and
# waits for the node to be idle. Then it submits tests/slurm/study.toml (a warm-up, a perturb
# sweep of two branches, a run and an analysis per branch: plain jobs and job arrays) with
# `whirl submit`, signals the warm-up's job with SIGUSR1 mid-run as Slurm does before a time
# limit (`scancel --signal=USR1 --batch`, what `--signal=B:USR1@120` sends), checks that it saved
# a checkpoint and requeued itself, and waits for every job to end. It checks that `whirl plan`
# shows every stage done, that every output's digest equals that of a local `whirl run` of the
# same study into another store, and that `whirl verify` is clean; then it stops the daemons.
#
# Exit codes: 0 passed; 1 failed (with the queue, the daemons' and the jobs' logs); 77 skipped
# (Slurm cannot be installed here: the reason is printed).
#
# Environment: WHIRL (the binary; default target/release/whirl), SLURM_TEST_KEEP=1 keeps the
# temporary folder.
set -uo pipefail

SKIP=77
cd "$(dirname "$0")/../.." || exit 1
root=$PWD
whirl=${WHIRL:-$root/target/release/whirl}
study=$root/tests/slurm/study.toml
name=slurm-test # the study's name: its jobs are named whirl-slurm-test-<stage>
started=$(date +%s)

say() { echo "slurm-test: $*"; }
skip() {
  say "skipped: $*"
  exit "$SKIP"
}

[ "$(id -u)" = 0 ] || skip "needs root, to install Slurm and run its daemons"
[ -x "$whirl" ] || {
  say "FAILED: no whirl binary at $whirl (build it first; make slurm-test does)"
  exit 1
}

tmp=$(mktemp -d /tmp/whirl-slurm-test.XXXXXX)
chmod 755 "$tmp" # munged runs as user munge and needs to reach its socket folder
export SLURM_CONF=$tmp/slurm.conf
pids=()

# Everything useful when something went wrong.
diagnostics() {
  echo "---- squeue"
  squeue -a -r -o "%i %j %T %r" 2>&1 | head -50
  echo "---- sacct"
  sacct -a -X -o JobID,JobName,State,ExitCode 2>&1 | head -50
  for job in $(squeue -h -a -r -o %i 2>/dev/null | head -20); do
    scontrol show job "$job" 2>&1 | head -30
  done
  for f in "$tmp"/log/* "$tmp"/munge/munged.log; do
    [ -f "$f" ] && { echo "---- $f"; tail -40 "$f"; }
  done
  for f in "$tmp/store/jobs/$name"/*.log; do
    [ -f "$f" ] && { echo "---- $f"; cat "$f"; }
  done
}

fail() {
  say "FAILED: $*"
  diagnostics
  exit 1
}

cleanup() {
  local rc=$?
  # The cluster is ours alone (SLURM_CONF): every job on it is this test's.
  if command -v scancel > /dev/null && [ -f "$SLURM_CONF" ] && [ ${#pids[@]} -gt 0 ]; then
    scancel --quiet --user=root 2> /dev/null
    sleep 1
  fi
  # slurmd first (it ends the job steps it still runs), then slurmctld, then munged.
  for pid in "${pids[@]}"; do
    kill "$pid" 2> /dev/null
    for _ in $(seq 1 50); do kill -0 "$pid" 2> /dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2> /dev/null
  done
  [ -f "$tmp/munge/munged.pid" ] && kill "$(cat "$tmp/munge/munged.pid")" 2> /dev/null
  if { [ "$rc" -ne 0 ] && [ "$rc" -ne "$SKIP" ]; } || [ "${SLURM_TEST_KEEP:-0}" = 1 ]; then
    say "kept $tmp"
  else
    rm -rf "$tmp"
  fi
}
trap cleanup EXIT

# ---- 1. Slurm and munge, from Debian's packages if missing.
missing=()
for cmd in slurmctld slurmd sbatch squeue scontrol scancel sinfo munged munge runuser; do
  command -v "$cmd" > /dev/null || missing+=("$cmd")
done
install_s=0
if [ ${#missing[@]} -gt 0 ]; then
  command -v apt-get > /dev/null ||
    skip "Slurm is not installed (missing: ${missing[*]}) and there is no apt-get to install it"
  say "installing slurm-wlm and munge (missing: ${missing[*]})"
  t0=$(date +%s)
  if ! (DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      slurm-wlm munge) > "$tmp/apt.log" 2>&1; then
    tail -20 "$tmp/apt.log"
    skip "apt-get could not install slurm-wlm and munge (its last lines are above)"
  fi
  install_s=$(($(date +%s) - t0))
  say "installed in $install_s s"
  for cmd in "${missing[@]}"; do
    command -v "$cmd" > /dev/null || skip "the packages installed, but \`$cmd\` is still missing"
  done
fi
t_ready=$(date +%s)

# ---- 2. munged, as user munge, with its own key and socket.
mkdir -p "$tmp/munge" "$tmp/munge-key" "$tmp/state" "$tmp/spool" "$tmp/log"
dd if=/dev/urandom of="$tmp/munge-key/munge.key" bs=1024 count=1 status=none
chown -R munge:munge "$tmp/munge" "$tmp/munge-key"
chmod 755 "$tmp/munge"
chmod 700 "$tmp/munge-key"
chmod 400 "$tmp/munge-key/munge.key"
socket=$tmp/munge/munge.socket
runuser -u munge -- munged --socket="$socket" --key-file="$tmp/munge-key/munge.key" \
  --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/munge/munged.log" \
  --seed-file="$tmp/munge/munged.seed" || fail "munged did not start"
for _ in $(seq 1 50); do [ -S "$socket" ] && break; sleep 0.1; done
munge -S "$socket" -n | unmunge -S "$socket" > /dev/null || fail "munge cannot encode and decode a credential"

# ---- 3. slurm.conf: one node (this machine, as slurmd -C sees it), one partition.
host=$(hostname -s)
node=$(slurmd -C 2> /dev/null | head -1 | sed 's/ UpTime=.*//')
case "$node" in
  NodeName=*) ;;
  *) node="NodeName=$host CPUs=$(nproc) RealMemory=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) * 9 / 10240))" ;;
esac
port_free() { ! (exec 3<> "/dev/tcp/127.0.0.1/$1") 2> /dev/null; }
port=""
for p in $(shuf -i 20000-29000 -n 20); do
  if port_free "$p" && port_free "$((p + 1))"; then
    port=$p
    break
  fi
done
[ -n "$port" ] || fail "no free pair of ports for slurmctld and slurmd"
cat > "$SLURM_CONF" << EOF
ClusterName=whirltest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF

# ---- 4. slurmctld and slurmd, in the foreground of background jobs (no systemd here).
slurmd -D -f "$SLURM_CONF" -N "$host" > "$tmp/log/slurmd.out" 2>&1 &
pids+=($!)
slurmctld -D -c -f "$SLURM_CONF" > "$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
state=""
for _ in $(seq 1 120); do
  state=$(sinfo -h -N -o %T 2> /dev/null | head -1)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || fail "the node is not idle after 60 s (sinfo says \`$state\`)"
say "slurm is up: $(sinfo -h -N -o '%N %T %c CPUs %m MB')"

# ---- 5. The reference: the same study run locally into another store.
"$whirl" --store "$tmp/local" run "$study" > "$tmp/local.out" 2>&1 ||
  fail "the local run failed: $(cat "$tmp/local.out")"

# ---- 6. Submit, and check the jobs' states right away.
store=$tmp/store
"$whirl" --store "$store" submit "$study" --time 00:10:00 > "$tmp/submit.out" 2>&1 ||
  fail "whirl submit failed: $(cat "$tmp/submit.out")"
cat "$tmp/submit.out"
jobs=$(grep -c '"job_id"' "$store/jobs/$name/jobs.json")
[ "$jobs" = 5 ] || fail "expected 5 jobs (one per stage), the record has $jobs"
warmup=$(squeue -h -n "whirl-$name-warmup" -o %i | head -1)
[ -n "$warmup" ] || fail "no warm-up job in the queue"
"$whirl" --store "$store" plan "$study" > "$tmp/plan-early.out" 2>&1 ||
  fail "whirl plan failed: $(cat "$tmp/plan-early.out")"
grep -E '^  outcome +[0-9]+ +[0-9]+_[01] PENDING' "$tmp/plan-early.out" > /dev/null ||
  fail "whirl plan does not show the analysis jobs pending: $(cat "$tmp/plan-early.out")"

# ---- 7. Warn the warm-up's job of its time limit mid-run, as --signal=B:USR1@120 does.
log=$store/jobs/$name/warmup-$warmup.log
for _ in $(seq 1 600); do
  grep -q 'steps/s' "$log" 2> /dev/null && break
  sleep 0.1
done
grep -q 'steps/s' "$log" 2> /dev/null || fail "the warm-up job did not start integrating within 60 s"
scancel --signal=USR1 --batch "$warmup" || fail "scancel --signal=USR1 --batch $warmup failed"
requeued=""
for _ in $(seq 1 300); do
  requeued=$(squeue -h -j "$warmup" -o "%T %r" 2> /dev/null)
  case "$requeued" in "PENDING BeginTime") break ;; esac
  sleep 0.1
done
[ "$requeued" = "PENDING BeginTime" ] ||
  fail "the signalled warm-up job was not requeued (squeue: \`$requeued\`)"
# A requeued job waits about two minutes before it is eligible again; let it start now.
scontrol update JobId="$warmup" StartTime=now || fail "scontrol could not release the requeued job"

# ---- 8. Wait for every job to end.
deadline=$(($(date +%s) + 240))
while [ -n "$(squeue -h -o %i 2> /dev/null)" ]; do
  [ "$(date +%s)" -lt "$deadline" ] || fail "jobs still queued after 240 s"
  sleep 1
done

# ---- 9. The checks.
grep -q "interrupted by SIGUSR1: run stage \`warmup\` saved a checkpoint at step" "$log" ||
  fail "the warm-up's log does not show the interruption"
grep -q "requeueing job $warmup to continue" "$log" || fail "the warm-up's log does not show the requeue"
resumed=$(grep -o 'warmup: running steps [0-9]*\.\.10000' "$log" | tail -1)
case "$resumed" in
  "warmup: running steps 0..10000" | "") fail "the requeued warm-up did not continue from its checkpoint: $(cat "$log")" ;;
esac
"$whirl" --store "$store" plan "$study" --json > "$tmp/plan.json" || fail "whirl plan --json failed"
nodes=$(grep -c '"state":' "$tmp/plan.json")
done_nodes=$(grep -c '"state": "done"' "$tmp/plan.json")
if [ "$nodes" != 8 ] || [ "$done_nodes" != 8 ]; then
  fail "not every stage is done ($done_nodes of $nodes nodes): $(cat "$tmp/plan.json")"
fi
"$whirl" --store "$store" plan "$study" > "$tmp/plan.out" || fail "whirl plan failed"
ended=$(grep -c 'ended; the stage is done' "$tmp/plan.out")
[ "$ended" = 5 ] || fail "whirl plan shows $ended of 5 jobs ended with their stage done: $(cat "$tmp/plan.out")"
for stage in filament warmup bent after outcome; do
  a=$("$whirl" --store "$store" show "$study" "$stage" --json | grep '"digest"')
  b=$("$whirl" --store "$tmp/local" show "$study" "$stage" --json | grep '"digest"')
  if [ -z "$a" ] || [ "$a" != "$b" ]; then
    fail "stage $stage: the digests under Slurm differ from the local run's: [$a] vs [$b]"
  fi
done
"$whirl" --store "$store" verify > "$tmp/verify.out" || fail "whirl verify: $(cat "$tmp/verify.out")"
"$whirl" --store "$store" submit "$study" | grep -q 'nothing to submit' ||
  fail "a second whirl submit of the finished study submitted something"

now=$(date +%s)
say "passed in $((now - t_ready)) s after the installation ($install_s s; $((now - started)) s in all): $resumed after SIGUSR1, every digest equal to the local run's"
