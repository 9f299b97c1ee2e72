"""examples/python/straight_offset.py runs (a short study), prints the pass rate with its
Wilson interval and writes its figure."""
import os
import re
import subprocess
import sys

import pytest


def test_straight_offset_example(root, tmp_path):
    pytest.importorskip("matplotlib")
    env = dict(os.environ, PYTHONPATH=os.path.join(root, "python"))
    png = tmp_path / "fig.png"
    p = subprocess.run([sys.executable, os.path.join(root, "examples", "python", "straight_offset.py"),
                        "--trials", "12", "--threads", "2", "--out", str(tmp_path / "s"),
                        "--png", str(png)], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    m = re.search(r"pass rate \|deviation_front_pct\| <= 6 %: ([0-9.]+) \((\d+) of (\d+)\), "
                  r"Wilson 95 % interval \[([0-9.]+), ([0-9.]+)\]", p.stdout)
    assert m, p.stdout
    rate, lo, hi = float(m.group(1)), float(m.group(4)), float(m.group(5))
    assert m.group(3) == "12" and lo <= rate <= hi
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20000
