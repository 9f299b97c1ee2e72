#!/usr/bin/env bash
# scripts/fuzz.sh BUILD NAME... — fuzz each libFuzzer harness BUILD/fuzz_NAME (built by
# `make fuzz`) for FUZZ_TIME seconds, FUZZ_JOBS harnesses at a time, then print one table:
# harness, executions, exec/s, corpus size, crashes. Exit 1 when any harness crashed (or
# failed to run), 0 otherwise. tests/fuzz/README.md.
#
# Each run starts from a fresh copy of tests/fuzz/corpus/NAME in BUILD/work/NAME, so the
# repository's corpus is not changed; FUZZ_MERGE=1 afterwards merges the inputs that add
# coverage into tests/fuzz/corpus/NAME (libFuzzer -merge=1). A crashing input (crash-*,
# leak-*, timeout-*, oom-*) is saved in BUILD/crashes/NAME/ and named in the table; the
# harness's output is in BUILD/logs/NAME.log. tests/fuzz/NAME.options, when present, holds more
# libFuzzer options for that harness (lines starting with # are comments).
#
#   FUZZ_TIME     seconds per harness (default 60)
#   FUZZ_JOBS     harnesses fuzzed at once (default 1; each uses one core)
#   FUZZ_TIMEOUT  seconds one input may take before it counts as a hang (default 10)
#   FUZZ_RSS_MB   memory one harness may use, and the largest single allocation, before it
#                 counts as a failure (default 3072: above the 2 GiB default memory limit of
#                 a road plan, tm_road_spec.mem_limit, which a valid INI may reach)
#   FUZZ_MERGE    1: merge new coverage into the repository corpus (default 0)
#   FUZZ_ARGS     more libFuzzer options, e.g. "-seed=1 -max_len=8192"
set -u
build=${1:?usage: scripts/fuzz.sh BUILD NAME...}
shift
[ $# -gt 0 ] || { echo "fuzz: no harness named" >&2; exit 2; }
time=${FUZZ_TIME:-60}
jobs=${FUZZ_JOBS:-1}
timeout=${FUZZ_TIMEOUT:-10}
rss=${FUZZ_RSS_MB:-3072}
merge=${FUZZ_MERGE:-0}
extra=${FUZZ_ARGS:-}
case "$time$jobs$timeout$rss" in *[!0-9]*) echo "fuzz: FUZZ_TIME, FUZZ_JOBS, FUZZ_TIMEOUT and FUZZ_RSS_MB are whole numbers" >&2; exit 2;; esac
[ "$jobs" -ge 1 ] || jobs=1

src=$(pwd)
mkdir -p "$build/work" "$build/logs" "$build/crashes" "$build/results"
# the harnesses' temp files: in memory when /dev/shm is there
tmproot=/dev/shm
[ -d "$tmproot" ] && [ -w "$tmproot" ] || tmproot="$build"
tmp=$(mktemp -d "$tmproot/terramc-fuzz-run-XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# fuzz_one NAME: run one harness; writes BUILD/results/NAME (execs exec/s corpus crashes rc path)
fuzz_one() {
  local n=$1 bin="$build/fuzz_$1" w="$build/work/$1" c="$build/crashes/$1"
  local log="$build/logs/$1.log" dict="" t0 rc
  rm -rf "$w"; mkdir -p "$w" "$c" "$tmp/$n"
  if [ -d "tests/fuzz/corpus/$n" ]; then cp -p "tests/fuzz/corpus/$n"/* "$w"/ 2>/dev/null; fi
  [ -f "tests/fuzz/$n.dict" ] && dict="-dict=tests/fuzz/$n.dict"
  local opts=""
  [ -f "tests/fuzz/$n.options" ] && opts=$(grep -v '^#' "tests/fuzz/$n.options" | tr '\n' ' ')
  # shellcheck disable=SC2086
  TMPDIR="$tmp/$n" TM_SOURCE_DIR="$src" \
    ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}" \
    UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}" \
    "$bin" -max_total_time="$time" -timeout="$timeout" -rss_limit_mb="$rss" \
      -print_final_stats=1 -artifact_prefix="$c/" $dict $opts $extra "$w" >"$log" 2>&1
  rc=$?
  local execs rate corpus art
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
  if [ -z "$execs" ]; then # killed before the final stats: the last status line
    execs=$(sed -n 's/^#\([0-9]*\).*/\1/p' "$log" | tail -n 1)
  fi
  corpus=$(find "$w" -type f | wc -l)
  art=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log" | grep -E '/(crash|leak|timeout|oom)-' | tr '\n' ' ')
  local ncrash=0
  [ -n "$art" ] && ncrash=$(printf '%s\n' $art | wc -l)
  if [ "$rc" -ne 0 ] && [ "$ncrash" -eq 0 ]; then ncrash=1; art="(exit $rc, see $log)"; fi
  if [ "$merge" = 1 ] && [ "$ncrash" -eq 0 ]; then
    TMPDIR="$tmp/$n" TM_SOURCE_DIR="$src" "$bin" -merge=1 -timeout="$timeout" \
      -rss_limit_mb="$rss" "tests/fuzz/corpus/$n" "$w" >>"$log" 2>&1 ||
      echo "fuzz: $n: merging into tests/fuzz/corpus/$n failed (see $log)" >&2
  fi
  printf '%s %s %s %s %s %s\n' "${execs:-0}" "${rate:-0}" "$corpus" "$ncrash" "$rc" "$art" \
    >"$build/results/$n"
  if [ "$ncrash" -eq 0 ]; then
    echo "fuzz: $n: ${execs:-0} executions (${rate:-0}/s), corpus $corpus, no crash"
  else
    echo "fuzz: $n: ${execs:-0} executions, CRASH: $art"
  fi
}

for n in "$@"; do
  [ -x "$build/fuzz_$n" ] || { echo "fuzz: $build/fuzz_$n is not built (make fuzz builds it)" >&2; exit 2; }
  rm -f "$build/results/$n"
done
echo "fuzz: ${#@} harness(es), $time s each, $jobs at a time; logs in $build/logs/"
running=0
for n in "$@"; do
  fuzz_one "$n" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n
    running=$((running - 1))
  fi
done
wait

fail=0
echo
printf '%-14s %14s %10s %8s %8s  %s\n' harness executions exec/s corpus crashes "crash input"
for n in "$@"; do
  if [ ! -s "$build/results/$n" ]; then
    printf '%-14s %14s %10s %8s %8s  %s\n' "$n" - - - 1 "(no result, see $build/logs/$n.log)"
    fail=1
    continue
  fi
  read -r execs rate corpus ncrash rc art <"$build/results/$n"
  printf '%-14s %14s %10s %8s %8s  %s\n' "$n" "$execs" "$rate" "$corpus" "$ncrash" "${art:-}"
  [ "$ncrash" -eq 0 ] || fail=1
done
if [ "$fail" -ne 0 ]; then
  echo "fuzz: FAILED: reproduce with $build/fuzz_NAME FILE (tests/fuzz/README.md)"
  exit 1
fi
echo "fuzz: every harness ran clean"
