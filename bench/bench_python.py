#!/usr/bin/python3
"""Benchmark of the Python package (issue #14), run by `make bench` (scripts/run-bench.sh).

1. Overhead per trial call: the tractor's straight trial (examples/tractor_straight_B.ini)
   through terramc.trial() (load, set-up, workspace, run with the trajectory, free) and
   through a re-used TrialSetup.run(), against the same calls from C (build/bench/
   bench_python, measured in the same run, interleaved with the Python rounds). Thread CPU
   time and wall time of each call; the smallest (a call undisturbed by other jobs on a
   shared machine) and the median; target: Python overhead < 5 %.
2. Road generation: 2^20 samples at 0.05 m of class B through terramc.road() and
   Road.generate() (the plan re-used, the library writing into a numpy array) against
   numpy's own irfft of the same spectrum: bench/numpy_irfft.py, the baseline of bench_road,
   whose bins and amplitudes are checked to be the plan's cells (but the two band-edge cells,
   whose width terramc trims to the band); per seed, best times of
   rounds interleaved with terramc's.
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


def bench_trials(build):
    """Per-call thread CPU and wall times of both sides, N_CALLS calls of each kind per round,
    3 rounds, C and Python interleaved; the smallest and the median over all calls."""
    setup = terramc.TrialSetup(INI)
    terramc.trial(INI)  # warm-up
    c_rounds = []
    py = {k: [] for k in ("call_cpu", "call_wall", "run_cpu", "run_wall")}
    for _ in range(3):
        c_rounds.append(c_side(build))
        for i in range(N_CALLS):
            c0, w0 = time.thread_time(), time.perf_counter()
            terramc.trial(INI, seed=i + 1)
            py["call_cpu"].append(time.thread_time() - c0)
            py["call_wall"].append(time.perf_counter() - w0)
            c0, w0 = time.thread_time(), time.perf_counter()
            setup.run(seed=i + 1)
            py["run_cpu"].append(time.thread_time() - c0)
            py["run_wall"].append(time.perf_counter() - w0)
    print("Python overhead per trial call, %s (%d calls of each kind, C and Python rounds "
          "interleaved; target < 5 %%)" % (INI, 3 * N_CALLS))
    for what, key in (("terramc.trial() vs load+set-up+run+free in C", "call"),
                      ("TrialSetup.run() vs tm_trial_run in C (re-used)", "run")):
        print("  " + what)
        for clock in ("cpu", "wall"):
            k = "%s_%s" % (key, clock)
            c_min = min(r["c_%s_min_s" % k] for r in c_rounds)
            c_med = float(np.median([r["c_%s_median_s" % k] for r in c_rounds]))
            p_min, p_med = min(py[k]), float(np.median(py[k]))
            print("    %-4s smallest: C %7.3f ms, Python %7.3f ms (%+6.2f %%);  median: C %7.3f ms, "
                  "Python %7.3f ms (%+6.2f %%)" % (clock, c_min * 1e3, p_min * 1e3,
                                                  (p_min - c_min) / c_min * 100.0, c_med * 1e3,
                                                  p_med * 1e3, (p_med - c_med) / c_med * 100.0))


def bench_package_overhead():
    """The package's own cost per call, paired: TrialSetup.run() and the bare cffi call
    lib.tm_trial_run (same set-up, workspace and record) alternate call by call, so slow
    drifts of a shared machine's load cancel in the difference of each pair."""
    from terramc import ffi, lib
    setup = terramc.TrialSetup(INI)
    setup.run()

    def bare(seed):
        w = setup._take()
        try:
            res, rec, n = ffi.new("tm_trial_result *"), ffi.new("double **"), ffi.new("size_t *")
            lib.tm_trial_run(setup._setup, w.ptr, seed, 0, res, rec, n)
            lib.free(rec[0])
        finally:
            setup._give(w)

    diffs, bares = [], []
    for i in range(3 * N_CALLS):
        c0 = time.thread_time()
        bare(i + 1)
        b = time.thread_time() - c0
        c0 = time.thread_time()
        setup.run(seed=i + 1)
        diffs.append(time.thread_time() - c0 - b)
        bares.append(b)
    d, b = float(np.median(diffs)), float(np.median(bares))
    print("  the package's own work per TrialSetup.run() (paired with the bare cffi call, %d "
          "pairs): median %+.3f ms CPU = %+.2f %% of the call" % (len(diffs), d * 1e3, d / b * 100.0))


def numpy_baseline(n, dx):
    """bench/numpy_irfft.py (the baseline bench_road uses), in its own process: the best per
    seed time of numpy's irfft road of the ISO 8608 class B spectrum on an n-point grid."""
    p = subprocess.run([sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                     "numpy_irfft.py"), str(n), str(dx), "10"],
                       capture_output=True, text=True, check=True)
    return float(p.stdout.split()[1])


def bench_road():
    n, dx = 1 << 20, 0.05
    length = (n - 1) * dx
    w0 = time.perf_counter()
    r = terramc.road("B", length=length, dx=dx, seed=1)
    first = time.perf_counter() - w0
    call = min(timed(lambda: terramc.road("B", length=length, dx=dx, seed=2)) for _ in range(3))
    # the same spectrum: numpy_irfft.py's bins and amplitudes are the plan's cells
    freq, _, sigma = r.plan_cells()
    m = r.fft_length
    df = 1.0 / (m * dx)
    bins = np.arange(int(np.ceil(0.011 / df)), int(np.floor(2.83 / df)) + 1)
    amp = np.sqrt(2.0 * 64e-6 * (bins * df / 0.1) ** -2.0 * df)
    same = (r.method == "fft" and m == n and len(bins) == len(freq)
            and np.array_equal(np.rint(freq / df).astype(np.int64), bins)
            # the two band-edge cells: terramc trims their width to the band
            and np.allclose(np.sqrt(2.0) * sigma[1:-1], amp[1:-1], rtol=1e-12, atol=0.0))
    z = np.empty(n)
    gen = ny = float("inf")
    for k in range(3):  # interleaved: both see the same load of a shared machine
        for s in range(10):
            gen = min(gen, timed(lambda: r.generate(3 + 10 * k + s, out=z)))
        ny = min(ny, numpy_baseline(n, dx))
    print("Road generation, class B, 2^20 samples at %g m (FFT length %d, %d cells)" % (dx, m, len(freq)))
    print("  terramc.road() first call (plan + FFTW planning + generation)  %8.2f ms" % (first * 1e3))
    print("  terramc.road() again (plan + generation)                       %8.2f ms" % (call * 1e3))
    print("  Road.generate(seed, out=z), plan re-used, per seed             %8.2f ms  x%.2f of numpy"
          % (gen * 1e3, gen / ny))
    print("  numpy irfft of the same spectrum (bench/numpy_irfft.py), per seed %5.2f ms%s"
          % (ny * 1e3, "" if same else "  (WARNING: the spectra differ)"))
    print("  variance: terramc %.4g m^2, expected from the plan %.4g m^2" % (np.var(z), r.variance_expected))


def timed(fn):
    w0 = time.perf_counter()
    fn()
    return time.perf_counter() - w0


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    bench_trials(build)
    bench_package_overhead()
    bench_road()


if __name__ == "__main__":
    main()
