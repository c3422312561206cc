"""Shared pytest fixtures.

Every process that starts rclpy must discover on localhost only and use a domain of its own; this
module sets both for the whole test session (a random ROS_DOMAIN_ID per run) before anything
imports rclpy, and child processes inherit them.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "ROBOGESTURE_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["ROBOGESTURE_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(110, 230))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("ROBOGESTURE_ROOT", str(REPO))
PROCS = Path(__file__).resolve().parent / "procs"


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes more than ~30 s")
    config.addinivalue_line("markers", "ros: starts rclpy processes")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture
def spawn(tmp_path):
    """Start a Python helper process from test/procs with the test's ROS environment; killed at teardown."""
    procs: list[subprocess.Popen] = []

    def _spawn(script: str, *args: str, log_name: str | None = None) -> subprocess.Popen:
        log = open(tmp_path / (log_name or f"{Path(script).stem}.log"), "w")
        p = subprocess.Popen(
            [sys.executable, str(PROCS / script), *map(str, args)],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=os.environ.copy(),
        )
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
