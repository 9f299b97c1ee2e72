"""Shared fixtures of the terramc pytest suite (issue #14 acceptance).

The CLI to compare against is $TM_BUILD/terramc (scripts/run-tests.sh exports TM_BUILD;
default: the repository's build/). Every test works in its own pytest tmp_path and runs the
CLI there, so the two sides read the same example files and write nothing elsewhere.
"""
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def _build_dir():
    b = os.environ.get("TM_BUILD") or "build"
    return b if os.path.isabs(b) else os.path.join(ROOT, b)


@pytest.fixture(scope="session")
def root():
    """The terramc tree (examples/ live here)."""
    return ROOT


@pytest.fixture(scope="session")
def cli_path():
    p = os.path.join(_build_dir(), "terramc")
    if not os.access(p, os.X_OK):
        pytest.fail("the CLI %s is missing: run make first" % p)
    return p


class Cli:
    """Runs `terramc ARGS` in a directory and returns (exit status, stdout, stderr)."""

    def __init__(self, path):
        self.path = path

    def __call__(self, *args, cwd=None, check=True):
        p = subprocess.run([self.path] + [str(a) for a in args], cwd=cwd or ROOT,
                           capture_output=True, text=True, timeout=300)
        if check and p.returncode != 0:
            raise AssertionError("terramc %s: exit %d: %s" % (" ".join(map(str, args)),
                                                             p.returncode, p.stderr))
        return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="session")
def cli(cli_path):
    return Cli(cli_path)


@pytest.fixture
def ex(root):
    """Absolute path of an example file: ex("tractor_straight_B.ini")."""
    return lambda name: os.path.join(root, "examples", name)
