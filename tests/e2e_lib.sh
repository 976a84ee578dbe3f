# Shared by the e2e scripts (sourced): a scratch folder, pass/fail counters and check().
# Each passing check prints its wall time, so a slow one can be found in the test log.
# A script that sets odd_paths=1 before sourcing works under a folder whose name holds a
# tab, a double quote, a backslash, a newline and non-ASCII (issue 21), so every path kdsm
# writes into a JSON file carries them; check_json_files then parses each file kdsm wrote.
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
if [ -n "${odd_paths:-}" ]; then
  work="$scratch/"$'odd\t"quote\\back\nline-'"üß日"
  mkdir "$work"
else
  work=$scratch
fi
script_start=$EPOCHREALTIME
# One sample T-shirt per script: its calls of the CLI share the shirt they all make
# (cloth::make_tshirt_cached); the first makes it, so that path is checked too.
export KDSM_CACHE_DIR="$work/cache"
failures=0
pass=0

# sample_kdsm: the path of the sample's KDSM at default build settings (`kdsm build
# --sample`). Under CTest the one fixture.sample_kdsm built for the run
# (KDSM_E2E_SAMPLE_KDSM); a script run alone builds its own, once. Never written to.
sample_kdsm() {
  if [ -n "${KDSM_E2E_SAMPLE_KDSM:-}" ]; then echo "$KDSM_E2E_SAMPLE_KDSM"; return; fi
  [ -f "$work/sample_kdsm/model.kdsm" ] || "$kdsm" build --sample --out "$work/sample_kdsm" >/dev/null 2>&1
  echo "$work/sample_kdsm/model.kdsm"
}
py=/usr/bin/python3  # Debian's, with numpy

elapsed() {  # elapsed START : seconds since START (an $EPOCHREALTIME), e.g. 3.2 s
  awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f s", b - a }'
}

check() {  # check NAME EXPECTED_RC PATTERN -- command... : exit code and an output line
  local name=$1 want=$2 pattern=$3
  shift 4
  local out rc t0=$EPOCHREALTIME
  out=$("$@" 2>&1)
  rc=$?
  local took; took=$(elapsed "$t0")
  if [ "$rc" != "$want" ]; then
    echo "FAIL $name: exit $rc, expected $want"; echo "$out" | tail -8; failures=$((failures + 1)); return
  fi
  if ! grep -Eq -- "$pattern" <<<"$out"; then
    echo "FAIL $name: output lacks /$pattern/"; echo "$out" | tail -8; failures=$((failures + 1)); return
  fi
  echo "ok   $name ($took)"; pass=$((pass + 1))
}

pycheck() {  # pycheck NAME SCRIPT ARGS... : the script raises (non-zero exit) on failure
  local name=$1 script=$2
  shift 2
  local out
  if out=$("$py" -c "$script" "$@" 2>&1); then
    echo "ok   $name${out:+: $out}"; pass=$((pass + 1))
  else
    echo "FAIL $name"; echo "$out" | tail -8; failures=$((failures + 1))
  fi
}

# check_json_files NAME MIN [SKIP]: every *.json under $work, and the JSON header of every
# *.safetensors, parses with Python's json (strictly: no NaN or Infinity), at least MIN
# files, and some string in them holds $work itself, its odd characters intact. SKIP: a
# regular expression of file names the script damaged on purpose.
check_json_files() {
  pycheck "$1" '
import json, os, re, struct, sys
work, least, skip = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def strict(c):
    raise ValueError("not JSON: " + c)
def strings(v):
    if isinstance(v, str):
        yield v
    elif isinstance(v, dict):
        for k, x in v.items():
            yield k
            yield from strings(x)
    elif isinstance(v, list):
        for x in v:
            yield from strings(x)
files, hits = 0, 0
for root, dirs, names in os.walk(work):
    for n in names:
        p = os.path.join(root, n)
        if skip and re.fullmatch(skip, n):
            continue
        if n.endswith(".json"):
            raw = open(p, "rb").read()
        elif n.endswith(".safetensors"):
            b = open(p, "rb").read()
            raw = b[8:8 + struct.unpack("<Q", b[:8])[0]]
        else:
            continue
        try:
            v = json.loads(raw.decode("utf-8"), parse_constant=strict)
        except Exception as e:
            raise SystemExit("%r: %s" % (p, e))
        if isinstance(v, dict) and "__metadata__" in v:
            v = {k: (json.loads(x) if k == "spec" else x) for k, x in v["__metadata__"].items()}
        files += 1
        hits += any(work in s for s in strings(v))
assert files >= least, "%d JSON files under the scratch folder, expected at least %d" % (files, least)
assert hits > 0, "no JSON file names the scratch folder"
print("%d files parse, %d name the scratch folder %r" % (files, hits, work[-40:]))
' "$work" "$2" "${3:-}"
}

finish() {  # the closing lines: counts, total time against the CTest limit; the exit status
  local total
  total=$(awk -v a="$script_start" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.0f", b - a }')
  echo "$(basename "$0"): $total s in all${KDSM_E2E_LIMIT:+, limit $KDSM_E2E_LIMIT s}"
  echo "$pass passed, $failures failed"
  [ "$failures" -eq 0 ]
}
