#!/usr/bin/env bash
# Scale-out on a real Slurm (issue 21): starts MUNGE and a single-node Slurm (slurmctld and
# slurmd, Debian's slurm-wlm) on this machine's loopback, submits the README's job-array
# script (scripts/slurm_generate.sh, checked verbatim against the README) for a 16-pose
# dataset in 4 shards, merges with `kdsm merge` in a job that depends on the array, and
# checks the merged dataset byte-identical to an unsharded run. A task requeued mid-run
# (killed and started again) continues its shard to the same bytes, a resubmitted array
# finds its shards finished, and an array whose ids do not start at 0 is refused.
# Everything is stopped afterwards.
# usage: e2e_slurm.sh path/to/kdsm
set -u
kdsm=$(realpath "$1")
. "$(dirname "$0")/e2e_lib.sh"
root=$(cd "$(dirname "$0")/.." && pwd)
job_script=$root/scripts/slurm_generate.sh

for tool in munged slurmctld slurmd sbatch scontrol sinfo; do
  if ! command -v "$tool" >/dev/null; then
    echo "FAIL e2e_slurm: $tool not found (Debian's slurm-wlm and munge: scripts/install_deps.sh installs them)"
    exit 1
  fi
done

# The README shows the script the test submits, byte for byte.
pycheck readme-shows-the-script '
import sys
readme, script = open(sys.argv[1]).read(), open(sys.argv[2]).read()
marker = "<!-- scripts/slurm_generate.sh -->\n```sh\n"
assert marker in readme, "the README has no marked copy of scripts/slurm_generate.sh"
shown = readme.split(marker, 1)[1].split("```\n", 1)[0]
assert shown == script, "the README copy of scripts/slurm_generate.sh differs from the file"
' "$root/README.md" "$job_script"

# MUNGE and Slurm, in a folder of their own (no paths with odd characters: Slurm's config
# file has no quoting), on two free loopback ports, stopped whatever happens.
sl=$scratch/slurm
mkdir -p "$sl/state" "$sl/spool"
chmod 711 "$scratch"  # munged wants its socket's folders searchable by all
chmod 755 "$sl"
stop_slurm() {
  [ -f "$sl/slurm.conf" ] && SLURM_CONF=$sl/slurm.conf scontrol shutdown >/dev/null 2>&1
  for pid in "$sl/slurmd.pid" "$sl/slurmctld.pid" "$sl/munged.pid"; do
    [ -f "$pid" ] && kill "$(cat "$pid")" 2>/dev/null
  done
  sleep 1
  rm -rf "$scratch"
}
trap stop_slurm EXIT
head -c 1024 /dev/urandom >"$sl/munge.key"
chmod 400 "$sl/munge.key"
if ! munged --key-file="$sl/munge.key" --socket="$sl/munge.sock" --pid-file="$sl/munged.pid" \
  --log-file="$sl/munged.log" --seed-file="$sl/munged.seed"; then
  echo "FAIL munged did not start"; cat "$sl/munged.log"; exit 1
fi
read -r ctld_port slurmd_port < <("$py" -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))')
host=$(hostname -s)
user=$(id -un)
cat >"$sl/slurm.conf" <<EOF
ClusterName=kdsmtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sl/munge.sock,cred_expire=5
StateSaveLocation=$sl/state
SlurmdSpoolDir=$sl/spool
SlurmctldPidFile=$sl/slurmctld.pid
SlurmdPidFile=$sl/slurmd.pid
SlurmctldLogFile=$sl/slurmctld.log
SlurmdLogFile=$sl/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
NodeName=kdsmnode NodeHostname=$host NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=4000 State=UNKNOWN
PartitionName=test Nodes=kdsmnode Default=YES MaxTime=30 State=UP
EOF
export SLURM_CONF=$sl/slurm.conf
slurmctld -f "$SLURM_CONF" && slurmd -f "$SLURM_CONF" -N kdsmnode
up=""
for _ in $(seq 60); do
  if [ "$(sinfo -h -N -o %t 2>/dev/null)" = idle ]; then up=1; break; fi
  sleep 0.5
done
if [ -z "$up" ]; then
  echo "FAIL the single-node Slurm did not come up"; tail -5 "$sl/slurmctld.log" "$sl/slurmd.log"; exit 1
fi
echo "ok   slurm-up: $(sinfo -V), node kdsmnode idle on 127.0.0.1:$ctld_port"
pass=$((pass + 1))

# The dataset: 16 poses of the sample, the fast drape ground truth, two methods.
n=16
options=(--kdsm "$(sample_kdsm)" --poses $n --ground-truth drape --methods hybrid,method1 --table-poses all
  --batch 2 --backend cpu --quiet)
check unsharded 0 "kdsm generate: $n poses" -- "$kdsm" generate --out "$work/full" --threads 1 "${options[@]}"

# The shards as a job array, and the merge as a job that runs once every task has ended
# well (`sbatch --wait` returns when it ends, with its exit code; it is killed if a task
# fails).
export KDSM=$kdsm
array=(--array=0-3 --cpus-per-task=1 --mem=500M --time=10)
jid=$(sbatch --parsable "${array[@]}" -o "$sl/generate-%a.out" "$job_script" "$work/shards" "${options[@]}")
if [ -z "$jid" ]; then
  echo "FAIL sbatch: no job id"; exit 1
fi
check array-then-merge 0 "" -- timeout 600 sbatch --wait --dependency=afterok:"$jid" --kill-on-invalid-dep=yes -o "$sl/merge.out" \
  --time=10 --wrap "\"$kdsm\" merge --out \"$work/merged\" \"$work\"/shards/*"
for i in 0 1 2 3; do
  check task-$i 0 "kdsm generate: $((n / 4)) poses" -- cat "$sl/generate-$i.out"
done
check merged 0 "kdsm merge: 4 shards, $n poses" -- cat "$sl/merge.out"
pycheck merged-byte-identical '
import glob, json, os, sys
full, merged = sys.argv[1], sys.argv[2]
arrays = sorted(os.path.basename(p) for p in glob.glob(full + "/*.npy"))
assert {"gt.npy", "inputs.npy", "d_hybrid.npy", "d_method1.npy"} <= set(arrays), arrays
for f in arrays + ["cloth.ply", "model.kdsm", "split.json"]:
    a, b = open(os.path.join(full, f), "rb").read(), open(os.path.join(merged, f), "rb").read()
    assert a == b, f + " differs"
m = json.load(open(merged + "/manifest.json"))
assert m["failures"] == [] and m["table1"]["evaluated_poses"] == int(sys.argv[3]), m["table1"]
print(len(arrays), "arrays")
' "$work/full" "$work/merged" $n

# Requeued mid-run, as Slurm does for a preempted job or a failed node (`#SBATCH --requeue`),
# a task is killed and started again, and continues its shard from its finished chunks.
long=(--kdsm "$(sample_kdsm)" --poses 48 --ground-truth drape --methods hybrid --table-poses all --batch 2
  --backend cpu --quiet)
check unsharded-48 0 "kdsm generate: 48 poses" -- "$kdsm" generate --out "$work/full48" --threads 1 "${long[@]}"
jid=$(sbatch --parsable --array=0-0 --cpus-per-task=1 --mem=500M --time=10 -o "$sl/long-%a.out" "$job_script" \
  "$work/long" "${long[@]}")
chunks() { find "$work/long/0/chunks" -type f 2>/dev/null | wc -l; }
for _ in $(seq 600); do [ "$(chunks)" -ge 2 ] && break; sleep 0.1; done
had=$(chunks)
check requeue 0 "" -- scontrol requeue "$jid"
for _ in $(seq 600); do [ -z "$(squeue -h -j "$jid" 2>/dev/null)" ] && break; sleep 0.5; done
check requeued-restarted 0 "Restarts=1" -- scontrol show job "$jid"
check requeued-resumed 0 "kdsm generate: 48 poses .*, [1-9][0-9]* resumed" -- cat "$sl/long-0.out"
pycheck requeued-byte-identical '
import glob, os, sys
full, shard, had = sys.argv[1], sys.argv[2], int(sys.argv[3])
assert had >= 2 and had < 24, "requeued after %d of 24 chunks: not mid-run" % had
arrays = sorted(os.path.basename(p) for p in glob.glob(full + "/*.npy"))
for f in arrays + ["split.json"]:
    assert open(os.path.join(full, f), "rb").read() == open(os.path.join(shard, f), "rb").read(), f + " differs"
print("requeued after %d of 24 chunks; %d arrays" % (had, len(arrays)))
' "$work/full48" "$work/long/0" "$had"

# Submitted again, every task finds its shard finished.
check resubmitted 0 "" -- timeout 300 sbatch --wait "${array[@]}" -o "$sl/again-%a.out" "$job_script" \
  "$work/shards" "${options[@]}"
check resubmitted-skips 0 "shard 3/4 is already finished" -- cat "$sl/again-3.out"
# Ids that do not start at 0 make no shard.
check ids-from-1 2 "" -- timeout 300 sbatch --wait --array=1-2 --cpus-per-task=1 --mem=100M --time=5 \
  -o "$sl/ids-%a.out" "$job_script" "$work/ids" "${options[@]}"
check ids-refused 0 "array ids 1-2 of 2 tasks: need 0-1" -- cat "$sl/ids-1.out"
check ids-no-shard 1 "" -- test -e "$work/ids/1"

finish
