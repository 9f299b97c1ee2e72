#!/usr/bin/python3
"""The class B straight-line offset study from Python (examples/study_straight_B.ini).

A Monte Carlo study of the tractor's 20 m straight run at 1.5 m/s on class B pavement, each
trial on its own random road and with its own manual alignment error ([T] §4,
docs/montecarlo.md §12): the pass rate of the GB/T 15370.4 criterion (|deviation| <= 6 %)
with its Wilson 95 % interval, a histogram of the front axle's lateral offset and the
trajectories of the first trials, drawn with matplotlib.

    make python
    PYTHONPATH=python /usr/bin/python3 examples/python/straight_offset.py [--trials N]
        [--threads T] [--out DIR] [--png FILE]

Defaults: the INI's 1000 trials on every core, DIR = study-straight-B, FILE =
DIR/straight_offset.png. Ctrl-C stops the study cleanly; run again with --resume.
"""
import argparse
import os
import sys

import matplotlib
matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import terramc  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
INI = os.path.join(HERE, "..", "study_straight_B.ini")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=None, help="number of trials (default: the INI's 1000)")
    ap.add_argument("--threads", type=int, default=0, help="worker threads (0 = every core)")
    ap.add_argument("--out", default="study-straight-B", help="study directory")
    ap.add_argument("--png", default=None, help="figure file (default OUT/straight_offset.png)")
    ap.add_argument("--resume", action="store_true", help="finish an interrupted study in OUT")
    a = ap.parse_args()

    def progress(p):
        if sys.stderr.isatty():
            sys.stderr.write("\r%d/%d trials, %d failed, %.1f s" % (p.done, p.total, p.failed, p.elapsed_s))

    try:
        s = terramc.study(INI, trials=a.trials, threads=a.threads, out=a.out, resume=a.resume,
                          progress=progress)
    except KeyboardInterrupt as e:
        sys.stderr.write("\n%s (add --resume)\n" % e)
        return 130
    finally:
        if sys.stderr.isatty():
            sys.stderr.write("\n")

    t = s.table
    ok = t["ok"]
    dev = t["deviation_front_pct"][ok]                 # [%] of the 20 m run
    offset = t["offset_front_m"][ok]                   # [m]
    distance = float(np.median(t["distance_m"][ok]))   # [m]
    limit_pct = 6.0                                    # GB/T 15370.4
    limit_m = limit_pct / 100.0 * distance

    # the pass rate of the criterion on both sides, with the library's Wilson interval
    k, n = int(np.count_nonzero(np.abs(dev) <= limit_pct)), int(ok.sum())
    lo, hi = terramc.wilson_interval(k, n)
    print("class B straight-line test, %d trials (%d failed), seed %d"
          % (s.trials, s.failed, s.seed))
    print("pass rate |deviation_front_pct| <= %g %%: %.4f (%d of %d), Wilson 95 %% interval [%.4f, %.4f]"
          % (limit_pct, k / n, k, n, lo, hi))
    for text, r in s.pass_rates.items():
        print("  %-28s %.4f  [%.4f, %.4f]" % (text, r["rate"], r["wilson95"][0], r["wilson95"][1]))
    m = s.metric("offset_front_m")
    print("front-axle offset: mean %.4f m, sd %.4f m, 95 %% CI of the mean [%.4f, %.4f] m"
          % (m["mean"], m["std"], m["ci95"][0], m["ci95"][1]))

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.25, 1]})
    # trajectories of the first trials (replayed: the same draws and road as in the study)
    ntraj = min(20, s.trials)
    for i in range(ntraj):
        tr = s.replay(i).trajectory
        ax1.plot(tr["front_x_m"] - tr["front_x_m"][0], tr["front_y_m"] * 100.0, lw=1.0, alpha=0.8)
    ax1.axhline(0.0, color="0.3", lw=0.8, ls="--")
    ax1.set_xlabel("distance along the line, x [m]")
    ax1.set_ylabel("front axle lateral position, y [cm]")
    ax1.set_title("Trajectories of the first %d trials" % ntraj)
    ax1.grid(True, alpha=0.3)

    ax2.hist(offset * 100.0, bins=max(10, min(40, n // 10)), color="#4477aa", edgecolor="white")
    for sgn in (-1, 1):
        ax2.axvline(sgn * limit_m * 100.0, color="#cc3311", lw=1.5, ls="--",
                    label="GB/T limit ±%g %% (±%.2f m)" % (limit_pct, limit_m) if sgn > 0 else None)
    ax2.axvline(m["mean"] * 100.0, color="k", lw=1.2, label="mean %.1f cm" % (m["mean"] * 100.0))
    ax2.set_xlabel("front axle offset after %.0f m [cm]" % distance)
    ax2.set_ylabel("trials")
    ax2.set_title("Offset histogram: pass rate %.1f %% [%.1f, %.1f] (Wilson 95 %%)"
                  % (100.0 * k / n, 100.0 * lo, 100.0 * hi), fontsize=10)
    ax2.legend(loc="upper left", fontsize=9)
    ax2.grid(True, alpha=0.3)
    fig.suptitle("Tractor straight-line offset test, class B road (ISO 8608), %d trials, 1.5 m/s"
                 % s.trials)
    fig.tight_layout()
    png = a.png or os.path.join(a.out, "straight_offset.png")
    fig.savefig(png, dpi=120)
    print("wrote %s" % png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
