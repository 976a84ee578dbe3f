#!/usr/bin/env bash
# expect_exit.sh RC PATTERN -- COMMAND...: passes when COMMAND exits with RC and its output
# (stdout and stderr) has a line matching the extended regex PATTERN. For tests of a failure
# itself (tests/CMakeLists.txt: the skip rule).
set -u
want=$1 pattern=$2
shift 3
out=$("$@" 2>&1)
rc=$?
if [ "$rc" != "$want" ]; then
  echo "FAIL: exit $rc, expected $want: $*"; echo "$out" | tail -20; exit 1
fi
if ! grep -Eq -- "$pattern" <<<"$out"; then
  echo "FAIL: output lacks /$pattern/: $*"; echo "$out" | tail -20; exit 1
fi
echo "ok: exit $rc and /$pattern/"
