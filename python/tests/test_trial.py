"""Trials through Python against `terramc trial` and `terramc run`: the same metrics bit for
bit, the same files, the trajectory as numpy arrays over the library's buffer."""
import configparser
import json
import os

import numpy as np

import terramc
from helpers import cjson_number, read_trials_csv

SHORT = {"maneuver.distance": 2, "road.length": 8}


def read(p):
    with open(p, "rb") as f:
        return f.read()


def test_metrics_and_files_same_as_cli(cli, ex, tmp_path):
    ini = ex("tractor_straight_B.ini")
    cli("trial", ini, "--seed", 7, "--set", "maneuver.speed=1.2", "--out", "t", "--no-figures",
        "--quiet", cwd=tmp_path)
    t = terramc.trial(ini, seed=7, set={"maneuver.speed": 1.2})
    assert t.ok and t.message == "" and (t.vehicle, t.maneuver) == ("tractor", "straight")
    j = json.loads(read(tmp_path / "t" / "metrics.json"))
    assert j["status"] == "ok" and j["seed"] == 7
    assert list(j["metrics"]) == list(t.metrics)
    for k, v in t.metrics.items():
        assert j["metrics"][k] == cjson_number(v), k
    for k in ("steps", "rhs_evals", "failures"):
        assert j["solver"][k] == t.solver[k]
    # the library's writers: the same bytes (metrics.json but for the CPU time)
    t.save(tmp_path / "p")
    assert read(tmp_path / "p" / "trajectory.csv") == read(tmp_path / "t" / "trajectory.csv")
    jp = json.loads(read(tmp_path / "p" / "metrics.json"))
    del jp["solver"]["cpu_s"], j["solver"]["cpu_s"]
    assert jp == j


def test_trial_metrics_exact_against_cli_study(cli, ex, tmp_path):
    """trials.csv holds the numbers exactly (shortest form that reads back): trial i of a study
    without distributions is TrialSetup.run(seed, trial=i), bit for bit."""
    ini = ex("tractor_straight_B.ini")
    cli("run", ini, "--trials", 3, "--threads", 2, "--out", "s", "--no-figures", "--quiet",
        cwd=tmp_path)
    rows = read_trials_csv(tmp_path / "s" / "trials.csv")
    setup = terramc.TrialSetup(ini)
    assert setup.seed == 1
    for i in range(3):
        t = setup.run(seed=1, trial=i, record=False)
        for name in setup.metric_names:
            if name in rows[i]:
                assert t.metrics[name] == rows[i][name], (i, name)


def test_trajectory_views_the_library_buffer(ex):
    t = terramc.trial(ex("tractor_straight_B.ini"), set=SHORT)
    assert t.rows.dtype == np.float64 and t.rows.shape == (len(t.trajectory["t_s"]), len(t.columns))
    assert not t.rows.flags.owndata            # a view of tm_trial_run's record, no copy
    y = t.trajectory["y_m"]
    assert np.shares_memory(y, t.rows) and np.shares_memory(t.table, t.rows)
    assert [c.name for c in t.columns][:3] == ["t_s", "x_m", "y_m"]
    assert t.table["x_m"][5] == t.trajectory["x_m"][5]
    assert {c.name: c.unit for c in t.columns}["heading_rad"] == "rad"
    assert t.units["offset_front_m"] == "m"
    # the block outlives the Trial object that made it
    rows = t.rows
    del t, y
    assert np.isfinite(rows).all()


def test_dict_config_equals_ini(ex):
    cp = configparser.ConfigParser(inline_comment_prefixes=(";",))
    cp.optionxform = str
    cp.read(ex("tractor_straight_B.ini"))
    cfg = {s: dict(cp[s]) for s in cp.sections()}
    cfg["vehicle"]["file"] = ex(os.path.join("vehicles", "tractor.ini"))
    cfg["maneuver"]["distance"] = 2.0          # numbers as numbers
    cfg["road"]["length"] = 8
    a = terramc.trial(cfg, seed=3)
    b = terramc.trial(ex("tractor_straight_B.ini"), seed=3, set=SHORT)
    assert a.metrics == b.metrics and np.array_equal(a.rows, b.rows)


def test_setup_reuse_and_per_trial_values(ex):
    s = terramc.TrialSetup(ex("tractor_straight_B.ini"), set=SHORT)
    a = s.run(seed=2)
    assert s.run(seed=2).metrics == a.metrics         # re-used workspace, same numbers
    v = s.run(seed=2, values={"maneuver.speed": 1.0})
    assert v.metrics["speed_mean_mps"] < 1.1 < a.metrics["speed_mean_mps"]
    assert s.run(seed=2).metrics == a.metrics         # the draw does not stick
    assert s.value("maneuver", "speed") == 1.5
    road = s.run(seed=2, road=True).road
    assert road.z.shape == (road.nx, road.ny) and road.dx == 0.1


def test_turning_trial_radii(ex):
    t = terramc.trial(ex("tractor_turn_front.ini"), set={"maneuver.turns": 1}, record=False)
    assert t.ok and len(t.radius_m) >= 1 and t.metrics["radius_mean_m"] > 0
    assert len(t.rows) == 0


def test_figures_same_as_cli(cli, ex, tmp_path, capfd):
    ini = ex("tractor_straight_B.ini")
    cli("trial", ini, "--set", "maneuver.distance=5", "--set", "road.length=11", "--out", "c",
        "--quiet", cwd=tmp_path)
    capfd.readouterr()
    t = terramc.trial(ini, set={"maneuver.distance": 5, "road.length": 11}, road=True)
    t.save(tmp_path / "p", figures=True)
    assert capfd.readouterr() == ("", "")              # the library prints nothing
    names = sorted(os.listdir(tmp_path / "c"))
    assert names == sorted(os.listdir(tmp_path / "p")) and "trajectories.png" in names
    for n in names:
        if n.endswith(".png") or n == "trajectory.csv":
            assert read(tmp_path / "p" / n) == read(tmp_path / "c" / n), n
