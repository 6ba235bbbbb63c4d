"""Shared fixtures of the packtree Python tests (run by ctest as `python_pytest`, label python).

ctest sets PYTHONPATH to the build's python/ folder, PACKTREE_SOURCE_DIR, PACKTREE_BINARY_DIR and
PACKTREE_OBS_DUMP (the C++ helper tests/python/obs_dump.cc)."""
import json
import os
import subprocess

import pytest

SOURCE_DIR = os.environ.get("PACKTREE_SOURCE_DIR",
                            os.path.join(os.path.dirname(__file__), "..", ".."))
BINARY_DIR = os.environ.get("PACKTREE_BINARY_DIR", os.path.join(SOURCE_DIR, "build"))


def model_path(name):
    return os.path.join(SOURCE_DIR, "models", name)


@pytest.fixture(scope="session")
def cli():
    """Runs the packtree command line; returns (exit code, stdout, stderr)."""
    path = os.path.join(BINARY_DIR, "tools", "packtree")
    if not os.path.exists(path):
        pytest.skip("the packtree CLI is not built (PACKTREE_BUILD_TOOLS)")

    def run(*args):
        p = subprocess.run([path, *args], capture_output=True, text=True, timeout=120)
        return p.returncode, p.stdout, p.stderr

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    def run(*args):
        code, out, err = cli(*args, "--json")
        assert code == 0, err
        return json.loads(out)

    return run


@pytest.fixture(scope="session")
def obs_dump():
    path = os.environ.get("PACKTREE_OBS_DUMP", os.path.join(BINARY_DIR, "python", "python_obs_dump"))
    if not os.path.exists(path):
        pytest.skip("python_obs_dump is not built (PACKTREE_BUILD_TESTS)")
    return path
