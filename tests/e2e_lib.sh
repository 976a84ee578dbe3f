# Shared by the e2e scripts (sourced): a scratch folder, pass/fail counters and check().
# Each passing check prints its wall time, so a slow one can be found in the test log.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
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


finish() {  # the closing lines: counts, total time against the CTest limit; the exit status
  local total
  total=$(awk -v a="$script_start" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.0f", b - a }')
  echo "$(basename "$0"): $total s in all${KDSM_E2E_LIMIT:+, limit $KDSM_E2E_LIMIT s}"
  echo "$pass passed, $failures failed"
  [ "$failures" -eq 0 ]
}
