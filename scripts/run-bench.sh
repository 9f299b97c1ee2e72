#!/usr/bin/env bash
# Run every benchmark in BUILD/bench. Baselines are measured in the same run.
set -eu
build=${1:-build}
np=$(/usr/bin/python3 bench/numpy_irfft.py $((1 << 20)) 0.05 10 | awk '/numpy_irfft_s/ {print $2}')
"$build"/bench/bench_road "$np"
for b in "$build"/bench/bench_*; do
  case "$b" in */bench_road | */bench_python) continue ;; esac
  [ -x "$b" ] && "$b"
done
# the Python package against the same calls from C (bench_python) and against numpy
py=${TM_PYTHON:-/usr/bin/python3}
PYTHONPATH="$PWD/python" "$py" bench/bench_python.py "$build"
