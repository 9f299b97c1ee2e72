#!/usr/bin/env bash
# Run every test program in BUILD/tests (cmocka), JOBS at a time (default: the number of
# cores, at most 2), print each one's report in name order, then one closing line that
# totals them: "tests: N passed, N failed" (the pytest suite of python/tests included when
# TM_PYTEST=1). Exit 1 when any test failed or a test program crashed before reporting.
# Test programs are independent (each works in its own mkdtemp directory), so running two
# at once only shortens the wall time.
set -u
build=${1:-build}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 1)}
[ "$jobs" -gt 2 ] && jobs=2
export TM_BUILD="$build"
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
tests=()
for t in "$build"/tests/test_*; do
  [ -x "$t" ] && tests+=("$t")
done
# run: at most $jobs at once; each writes its report and exit status into $logs
running=0
for t in "${tests[@]}"; do
  n=$(basename "$t")
  ( "$t" >"$logs/$n.out" 2>&1; echo $? >"$logs/$n.rc" ) &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n
    running=$((running - 1))
  fi
done
wait
pass=0; fail=0; crashed=0
for t in "${tests[@]}"; do
  n=$(basename "$t")
  out=$(cat "$logs/$n.out"); rc=$(cat "$logs/$n.rc")
  printf '%s\n' "$out"
  p=$(printf '%s\n' "$out" | sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' | tail -n 1)
  f=$(printf '%s\n' "$out" | sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' | tail -n 1)
  if [ -z "$p" ] && [ -z "$f" ]; then
    echo "run-tests: $t exited $rc without a cmocka summary"
    crashed=$((crashed + 1)); fail=$((fail + 1))
    continue
  fi
  pass=$((pass + ${p:-0})); fail=$((fail + ${f:-0}))
  if [ "$rc" -ne 0 ] && [ -z "$f" ]; then
    echo "run-tests: $t exited $rc"
    fail=$((fail + 1))
  fi
done
# The Python package's pytest suite (python/tests, issue #14) after the C tests, when the
# Makefile asks for it (TM_PYTEST=1: the optimised build, package built by `make python`);
# its passes and failures (failures + errors, from its JUnit report) join the totals.
if [ "${TM_PYTEST:-0}" = 1 ]; then
  py=${TM_PYTHON:-/usr/bin/python3}
  junit="$logs/pytest.xml"
  PYTHONPATH="$PWD/python${PYTHONPATH:+:$PYTHONPATH}" "$py" -m pytest -q -p no:cacheprovider \
    --junitxml="$junit" python/tests >"$logs/pytest.out" 2>&1
  prc=$?
  cat "$logs/pytest.out"
  counts=$("$py" -c 'import sys, xml.etree.ElementTree as E
r = E.parse(sys.argv[1]).getroot()
s = r if r.tag == "testsuite" else r.find("testsuite")
t, f, e, k = (int(s.get(a, 0)) for a in ("tests", "failures", "errors", "skipped"))
print(t - f - e - k, f + e)' "$junit" 2>/dev/null)
  if [ -z "$counts" ]; then
    echo "run-tests: pytest exited $prc without a report"
    fail=$((fail + 1))
  else
    read -r pp pf <<<"$counts"
    echo "run-tests: pytest (python/tests): $pp passed, $pf failed"
    pass=$((pass + pp)); fail=$((fail + pf))
    if [ "$prc" -ne 0 ] && [ "$pf" -eq 0 ]; then
      echo "run-tests: pytest exited $prc"
      fail=$((fail + 1))
    fi
  fi
fi
echo "tests ($build): $pass passed, $fail failed"
[ "$fail" -eq 0 ]
