# Shared by the e2e scripts (sourced): a scratch folder, pass/fail counters and check().
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
pass=0
py=/usr/bin/python3  # Debian's, with numpy

check() {  # check NAME EXPECTED_RC PATTERN -- command... : exit code and an output line
  local name=$1 want=$2 pattern=$3
  shift 4
  local out rc
  out=$("$@" 2>&1)
  rc=$?
  if [ "$rc" != "$want" ]; then
    echo "FAIL $name: exit $rc, expected $want"; echo "$out" | tail -8; failures=$((failures + 1)); return
  fi
  if ! grep -Eq -- "$pattern" <<<"$out"; then
    echo "FAIL $name: output lacks /$pattern/"; echo "$out" | tail -8; failures=$((failures + 1)); return
  fi
  echo "ok   $name"; pass=$((pass + 1))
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

