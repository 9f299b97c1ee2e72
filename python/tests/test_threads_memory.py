"""Long calls release the GIL, so two Python threads run trials at once; 1000 create / run /
free loops keep the resident memory flat."""
import os
import threading
import time

import pytest

import terramc

LONG = {"maneuver.distance": 60, "road.length": 66, "road.width": 9}  # ~0.1 s
SHORT = {"maneuver.distance": 1, "road.length": 7}


def test_the_gil_is_released_inside_a_trial(ex):
    """While a worker thread is inside tm_trial_run, this thread keeps executing Python
    bytecode. Were the GIL held across the C call, no bytecode could run here between the
    call's start and end (a held GIL is not given up by C code); so the span of this
    thread's ticks inside the worker's call is near zero with a held GIL and close to the
    call's length with a released one. No clock threshold on the machine's speed: the span
    is compared with the same call's duration, which a loaded machine stretches alike."""
    setup = terramc.TrialSetup(ex("tractor_straight_B.ini"), set=LONG)
    setup.run(record=False)
    mark = {}

    def worker():
        mark["t0"] = time.perf_counter()
        setup.run(record=False)
        mark["t1"] = time.perf_counter()

    ticks = []
    th = threading.Thread(target=worker)
    th.start()
    while th.is_alive():
        ticks.append(time.perf_counter())
    th.join()
    t0, t1 = mark["t0"], mark["t1"]
    inside = [t for t in ticks if t0 < t < t1]
    span = inside[-1] - inside[0] if len(inside) > 1 else 0.0
    assert span > 0.5 * (t1 - t0), "ticks spanned %.4f s of a %.4f s call" % (span, t1 - t0)


def test_two_threads_run_trials_faster_than_one_after_the_other(ex):
    """The acceptance item as stated: wall time of 2 x 3 trials in two threads against the
    same 6 trials in one thread. Ideal ratio 0.5 on two free cores; passes below 0.85. The
    machine must have two cores to give (skip otherwise), and a time ratio is at the mercy
    of other load: up to 3 attempts, and when every attempt was slowed by a busy machine
    (the threads' CPU time fell short of their wall time) the test is skipped, not failed --
    the GIL test above proves the release independently of load."""
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:
        ncpu = os.cpu_count() or 1
    if ncpu < 2:
        pytest.skip("one CPU: two threads cannot be faster")
    setups = [terramc.TrialSetup(ex("tractor_straight_B.ini"), set=LONG) for _ in range(2)]
    for s in setups:
        s.run(record=False)
    cpu = {}

    def three(k):
        c0 = time.thread_time()
        for seed in (1, 2, 3):
            setups[k].run(seed=seed, record=False)
        cpu[k] = time.thread_time() - c0

    ratios, busy = [], []
    for _ in range(3):
        w0 = time.perf_counter()
        three(0)
        three(1)
        seq = time.perf_counter() - w0
        seq_cpu = cpu[0] + cpu[1]
        threads = [threading.Thread(target=three, args=(k,)) for k in (0, 1)]
        w0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        par = time.perf_counter() - w0
        ratios.append(par / seq)
        # each thread had a core to itself only if its CPU time is near the parallel wall
        busy.append(seq_cpu < 0.8 * seq or max(cpu.values()) < 0.8 * par)
        if ratios[-1] < 0.85:
            return
    if all(busy):
        pytest.skip("machine too busy to time threads: ratios %s" % ["%.2f" % r for r in ratios])
    pytest.fail("two threads took %s of the sequential time" % ["%.2f" % r for r in ratios])


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_1000_loops_keep_rss_flat(ex, tmp_path):
    """Create, run and free 1000 trials (set-up, workspace, trajectory), 1000 roads and 100
    studies; resident memory may not grow by more than 4 MB after a warm-up (a leaked
    trajectory alone would be ~0.25 MB per 30 loops, a leaked set-up far more)."""
    ini = ex("tractor_straight_B.ini")

    def trials(n):
        for i in range(n):
            t = terramc.trial(ini, seed=i, set=SHORT)
            assert t.ok
            del t

    def roads(n):
        for i in range(n):
            r = terramc.road("C", length=50, seed=i)
            r.fit
            del r

    def studies(n):
        for i in range(n):
            s = terramc.study(ex("study_straight_B.ini"), trials=1, threads=1,
                              out=str(tmp_path / "s"), set=SHORT, trajectories=False,
                              force=True)
            s.summary, s.table
            del s

    trials(100), roads(100), studies(10)
    before = rss_bytes()
    trials(1000)
    roads(1000)
    studies(100)
    grown = rss_bytes() - before
    assert grown < 4 * 1024 * 1024, "RSS grew by %.2f MB" % (grown / 1048576.0)
