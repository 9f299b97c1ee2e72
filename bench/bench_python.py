#!/usr/bin/python3
"""Benchmark of the Python package (issue #14), run by `make bench` (scripts/run-bench.sh).

1. Overhead per trial call: the tractor's straight trial (examples/tractor_straight_B.ini)
   through terramc.trial() (load, set-up, workspace, run with the trajectory, free) and
   through a re-used TrialSetup.run(), against the same calls from C (build/bench/
   bench_python, measured in the same run, interleaved with the Python rounds). Thread CPU
   time per call (the figure that load on a shared machine disturbs least) and wall time;
   target: Python overhead < 5 %.
2. Road generation: 2^20 samples at 0.05 m of class B through terramc.road() and
   Road.generate() (the plan re-used, the library writing into a numpy array) against
   numpy's own irfft of the same spectrum (the plan's cells, FFT length and amplitudes;
   phases drawn by numpy), per seed.
Prints times and ratios; never fails on time.

    PYTHONPATH=python /usr/bin/python3 bench/bench_python.py [BUILD]
"""
import os
import subprocess
import sys
import time

import numpy as np

import terramc

INI = "examples/tractor_straight_B.ini"
N_CALLS = 20


def c_side(build):
    p = subprocess.run([os.path.join(build, "bench", "bench_python"), INI, str(N_CALLS)],
                       capture_output=True, text=True, check=True)
    return {k: float(v) for k, v in (ln.split() for ln in p.stdout.split("\n") if ln.strip())}


def per_call(fn, n):
    """Mean thread CPU and wall time per call of fn(i), i < n."""
    c0, w0 = time.thread_time(), time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.thread_time() - c0) / n, (time.perf_counter() - w0) / n


def bench_trials(build):
    setup = terramc.TrialSetup(INI)
    terramc.trial(INI)  # warm-up
    best = {}

    def keep(key, v):
        best[key] = min(best.get(key, float("inf")), v)

    for _ in range(3):  # C and Python rounds interleaved: both see the same machine load
        c = c_side(build)
        for k, v in c.items():
            keep(k, v)
        cc, cw = per_call(lambda i: terramc.trial(INI, seed=i + 1), N_CALLS)
        keep("py_call_cpu_s", cc)
        keep("py_call_wall_s", cw)
        rc, rw = per_call(lambda i: setup.run(seed=i + 1), N_CALLS)
        keep("py_run_cpu_s", rc)
        keep("py_run_wall_s", rw)
    print("Python overhead per trial call, %s (best of 3 rounds of %d calls; target < 5 %%)"
          % (INI, N_CALLS))
    for what, key in (("terramc.trial() vs load+set-up+run+free in C", "call"),
                      ("TrialSetup.run() vs tm_trial_run in C (re-used)", "run")):
        for clock in ("cpu", "wall"):
            c, p = best["c_%s_%s_s" % (key, clock)], best["py_%s_%s_s" % (key, clock)]
            print("  %-48s %-4s  C %8.3f ms  Python %8.3f ms  overhead %+6.2f %%"
                  % (what, clock, c * 1e3, p * 1e3, (p - c) / c * 100.0))


def bench_road():
    n, dx = 1 << 20, 0.05
    length = (n - 1) * dx
    w0 = time.perf_counter()
    r = terramc.road("B", length=length, dx=dx, seed=1)
    first = time.perf_counter() - w0
    call = min(timed(lambda: terramc.road("B", length=length, dx=dx, seed=2)) for _ in range(3))
    z = np.empty(n)
    gen = min(timed(lambda s=s: r.generate(s, out=z)) for s in range(3, 13))
    # numpy: the same spectrum (the plan's cells on its FFT grid), phases from numpy
    freq, _, sigma = r.plan_cells()
    m = r.fft_length
    df = 1.0 / (m * dx)
    bins = np.rint(freq / df).astype(np.int64)
    assert r.method == "fft" and np.max(np.abs(freq / df - bins)) < 1e-6
    amp = np.sqrt(2.0) * sigma
    rng = np.random.default_rng(1)

    def numpy_road():
        phase = rng.uniform(0.0, 2.0 * np.pi, bins.size)
        spec = np.zeros(m // 2 + 1, dtype=np.complex128)
        spec[bins] = (amp * np.exp(1j * phase)) * (-0.5j) * m   # sum amp sin(2 pi n x + phase)
        return np.fft.irfft(spec, m)[:n]

    ny = min(timed(numpy_road) for _ in range(10))
    zn = numpy_road()
    print("Road generation, class B, 2^20 samples at %g m (FFT length %d, %d cells)" % (dx, m, bins.size))
    print("  terramc.road() first call (plan + FFTW planning + generation)  %8.2f ms" % (first * 1e3))
    print("  terramc.road() again (plan + generation)                       %8.2f ms" % (call * 1e3))
    print("  Road.generate(seed, out=z), plan re-used, per seed             %8.2f ms  x%.2f of numpy"
          % (gen * 1e3, gen / ny))
    print("  numpy irfft of the same spectrum, per seed                     %8.2f ms" % (ny * 1e3))
    print("  variance check: terramc %.4g m^2, numpy %.4g m^2, plan %.4g m^2"
          % (np.var(z), np.var(zn), r.variance_expected))


def timed(fn):
    w0 = time.perf_counter()
    fn()
    return time.perf_counter() - w0


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    bench_trials(build)
    bench_road()


if __name__ == "__main__":
    main()
