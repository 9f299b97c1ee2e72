"""Bad input raises terramc.Error (the subclass of its status) with the message the CLI prints
after "terramc CMD: ", and nothing is written; the library prints nothing."""
import os

import numpy as np
import pytest

import terramc
from helpers import listing


def cli_message(cli, cmd, *args, cwd):
    rc, out, err = cli(cmd, *args, cwd=cwd, check=False)
    assert rc == 2 and out == ""
    prefix = "terramc %s: " % cmd
    assert err.startswith(prefix) and err.endswith("\n") and err.count("\n") == 1, err
    return err[len(prefix):-1]


ROAD_CASES = [
    (["--dx", "0.3"], dict(dx=0.3)),
    (["--waviness", "12"], dict(waviness=12)),
    (["--band", "3:2"], dict(band=(3, 2))),
    # passes the CLI's own sample-count check (8 bytes a sample: 0.061 MiB), refused by the
    # library's (profile, cells and work arrays: 0.37 MiB)
    (["--class", "B", "--max-memory", "0.1"], dict(cls="B", max_memory=0.1)),
]

# a memory-limit message names the option that raises the limit: the CLI's, or the keyword
CLI_OPTION_NAMES = [("with --max-memory MiB", "with max_memory (MiB)")]


@pytest.mark.parametrize("args,kwargs", ROAD_CASES)
def test_road_bad_input(cli, tmp_path, capfd, args, kwargs):
    msg = cli_message(cli, "road", *args, "--length", "400", "-o", "x.csv", cwd=tmp_path)
    capfd.readouterr()
    with pytest.raises(terramc.Error) as e:
        terramc.road(length=400, **kwargs)
    for cli_name, py_name in CLI_OPTION_NAMES:
        msg = msg.replace(cli_name, py_name)
    assert str(e.value) == e.value.message == msg
    assert isinstance(e.value, (terramc.InvalidArgument, terramc.LimitExceeded))
    assert e.value.code in (terramc.InvalidArgument.code, terramc.LimitExceeded.code)
    assert e.value.status == terramc.ffi.string(terramc.lib.tm_strerror(e.value.code)).decode()
    assert listing(tmp_path) == []                     # the CLI wrote nothing either
    assert capfd.readouterr() == ("", "")               # nothing printed


def test_gd0_out_of_range_is_the_librarys_message():
    with pytest.raises(terramc.InvalidArgument, match=r"gd0 = -1e-06 m\^3 is not valid"):
        terramc.road(gd0=-1e-6)
    with pytest.raises(terramc.InvalidArgument, match="not an ISO 8608 class"):
        terramc.road("J")
    with pytest.raises(terramc.InvalidArgument, match="give cls or gd0, not both"):
        terramc.road("B", gd0=1e-5)


TRIAL_CASES = [
    {"maneuver.speed": 99},
    {"maneuver.spede": 1},
    ["maneuverspeed"],
    {"road.class": "Q"},
    {"vehicle.m_rear": -5},
]


@pytest.mark.parametrize("sets", TRIAL_CASES)
def test_trial_bad_input(cli, ex, tmp_path, capfd, sets):
    texts = ["%s=%s" % kv for kv in sets.items()] if isinstance(sets, dict) else sets
    args = [a for s in texts for a in ("--set", s)]
    msg = cli_message(cli, "trial", ex("tractor_straight_B.ini"), *args, "--out", "t", cwd=tmp_path)
    capfd.readouterr()
    with pytest.raises(terramc.InvalidArgument) as e:
        terramc.trial(ex("tractor_straight_B.ini"), set=sets)
    assert str(e.value) == msg and e.value.code == terramc.InvalidArgument.code
    assert isinstance(e.value, ValueError)
    assert listing(tmp_path) == []
    assert capfd.readouterr() == ("", "")


def test_missing_ini(cli, tmp_path):
    msg = cli_message(cli, "trial", "nope.ini", "--out", "t", cwd=tmp_path)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with pytest.raises(terramc.InvalidArgument) as e:
            terramc.trial("nope.ini")
    finally:
        os.chdir(cwd)
    # a path that cannot be used is bad input (TM_EINVAL, the CLI's exit 2), as for every
    # reader; FileError is for a machine's failure to read or write
    assert str(e.value) == msg == "cannot read 'nope.ini': No such file or directory"
    assert listing(tmp_path) == []


STUDY_CASES = [
    {"study.primary": "nope"},
    {"maneuver.speed": "normal(1.5)"},
    {"study.criterion": "speed_mean_mps << 3"},
    {"study.trials": 0},
]


@pytest.mark.parametrize("sets", STUDY_CASES)
def test_study_bad_input(cli, ex, tmp_path, capfd, sets):
    args = [a for kv in sets.items() for a in ("--set", "%s=%s" % kv)]
    msg = cli_message(cli, "run", ex("study_straight_B.ini"), *args, "--out", "s", cwd=tmp_path)
    capfd.readouterr()
    with pytest.raises(terramc.InvalidArgument) as e:
        terramc.study(ex("study_straight_B.ini"), set=sets, out=str(tmp_path / "s"))
    assert str(e.value) == msg
    assert listing(tmp_path) == [] and not (tmp_path / "s").exists()
    assert capfd.readouterr() == ("", "")


def test_dict_config_messages_name_the_value(ex):
    cfg = {"road": {"class": "B", "length": 26, "width": 5, "dx": 0.1, "dy": 0.17},
           "ground": {"model": "rigid"}, "vehicle": {"file": ex("vehicles/tractor.ini")},
           "maneuver": {"type": "straight", "speed": 99, "distance": 20}}
    with pytest.raises(terramc.InvalidArgument, match=r"config: \[maneuver\] speed = 99 m/s is out of range"):
        terramc.trial(cfg)
    cfg["maneuver"]["speed"] = 1.5
    assert terramc.trial(cfg, record=False).ok


def test_bad_options_and_paths(ex, tmp_path):
    with pytest.raises(terramc.InvalidArgument, match="trials = 0 is not valid"):
        terramc.Study(ex("study_straight_B.ini"), trials=0, out=str(tmp_path / "s"))
    with pytest.raises(terramc.InvalidArgument, match="threads = 5000 is not valid"):
        terramc.Study(ex("study_straight_B.ini"), threads=5000, out=str(tmp_path / "s"))
    assert listing(tmp_path) == []
    fld = terramc.road("B", length=5, seed=1).field(1.0)
    with pytest.raises(terramc.FileError):
        fld.to_crg(tmp_path / "no" / "such" / "dir" / "f.crg")
    with pytest.raises(terramc.InvalidArgument, match="max_error"):
        fld.mesh(-1.0)
    assert listing(tmp_path) == []


def test_classify_bad_spacing(cli, tmp_path):
    with open(tmp_path / "p.csv", "w") as f:
        f.write("x_m,z_m\n")
        for i in range(400):
            f.write("%r,%r\n" % (i * 0.05 + (0.01 if i == 200 else 0.0), np.sin(i * 0.1) * 1e-3))
    msg = cli_message(cli, "classify", "p.csv", cwd=tmp_path)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with pytest.raises(terramc.FormatError) as e:
            terramc.classify("p.csv")
    finally:
        os.chdir(cwd)
    assert str(e.value) == msg
    x = np.arange(400) * 0.05
    x[200] += 0.01
    with pytest.raises(terramc.FormatError, match="expected uniform spacing within 1e-06"):
        terramc.classify(x, np.zeros(400))
