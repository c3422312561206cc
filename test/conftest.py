"""Shared pytest fixtures.

Every process that starts rclpy must discover on localhost only and use a domain of its own; this
module sets both for the whole test session (a random ROS_DOMAIN_ID per run) before anything
imports rclpy, and child processes inherit them.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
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
# state that outlives a process (the bridge's e-stop latch): the test session's own, never the user's;
# launch_node gives each test's processes a folder of their own below it
os.environ["ROBOGESTURE_STATE_DIR"] = tempfile.mkdtemp(prefix="robogesture_state_")
PROCS = Path(__file__).resolve().parent / "procs"
INSTALL = REPO / "install"


TIER_MARKERS = ("ros", "slow")  # the tiers beyond the fast one (registered in pytest.ini)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark every test that is neither ``ros`` nor ``slow`` as ``unit``: the fast tier.

    ``./scripts/test.sh --fast`` selects ``-m unit``; running before pytest's own ``-m`` deselection
    (tryfirst) lets the expression see the marker. Unmarked tests are fast by default, so a heavy new
    test must say so with ``ros`` or ``slow``.
    """
    for item in items:
        if not any(item.get_closest_marker(m) for m in TIER_MARKERS):
            item.add_marker(pytest.mark.unit)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def tiny_gesture_model(tmp_path_factory) -> dict:
    """A tiny aligner + generator trained for 20 steps on the synthetic task, in the shipped layout.

    For the node and graph tests, which need real checkpoints of the robot's joint space that load
    in seconds (the shipped models are larger and their motion is not what those tests check).
    Returns {"cfg", "aligner", "generator", "names", "joints"}.
    """
    import numpy as np

    from robogesture.audio.tokenizer import make_tokenizer
    from robogesture.gestures.library import load_library
    from robogesture.models.checkpoint import export_stages
    from robogesture.models.config import TrainConfig
    from robogesture.models.joints import JointSpace
    from robogesture.models.synthetic import SyntheticGestureData, tiny_model_config
    from robogesture.models.train import DataBundle, Trainer
    from robogesture.robot import RobotConfig

    robot = RobotConfig.load()
    tok = make_tokenizer()
    joints = JointSpace.from_robot(robot)
    cfg = tiny_model_config(joints.dim, tok.frame_rate, tok.codebook_size, tok.num_codebooks, 4)
    data = SyntheticGestureData(cfg.aligner, joints, utterances=8, seconds=4.0, batch_size=8, seed=0)
    mean, std = data.motion_statistics()
    train_cfg = TrainConfig(
        stage=2,
        max_steps=20,
        batch_size=8,
        lr=3e-3,
        warmup_steps=2,
        val_every=10**6,
        val_batches=1,
        ckpt_every=10**6,
        log_every=100,
        num_threads=1,
    )
    out = tmp_path_factory.mktemp("tiny_model")
    bundle = DataBundle(data, joints, None, (mean, std, np.asarray(robot.rest, np.float32)))
    trainer = Trainer(cfg, train_cfg, bundle, out / "run", progress=False)
    trainer.run()
    names = ["none", *load_library().names[:4]]
    a_dir, g_dir = export_stages(
        trainer.model, out, cfg.inference, {"tokenizer": tok.name, "classes": {"names": names}}
    )
    return {"cfg": cfg, "aligner": a_dir, "generator": g_dir, "names": names, "joints": list(robot.joint_names)}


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


@pytest.fixture
def launch_node(tmp_path):
    """Start an installed ROS executable with a params file; SIGINT (then kill after 20 s) at teardown.

    ``_launch(package, executable, *ros_args, params=None, log_name=None)`` runs
    ``install/<package>/lib/<package>/<executable> --ros-args --params-file <params> *ros_args`` with
    the test's environment; ``params`` defaults to ``config/<executable>.yaml``, and stdout + stderr
    go to ``tmp_path/<log_name or executable>.log``.
    """
    procs: list[subprocess.Popen] = []

    def _launch(
        package: str, executable: str, *ros_args: str, params: str | Path | None = None, log_name: str | None = None
    ) -> subprocess.Popen:
        exe = INSTALL / package / "lib" / package / executable
        assert exe.is_file(), f"{exe} is missing: build the workspace with colcon first"
        params = REPO / "config" / f"{executable}.yaml" if params is None else Path(params)
        cmd = [str(exe), "--ros-args", "--params-file", str(params), *map(str, ros_args)]
        env = {**os.environ, "ROBOGESTURE_STATE_DIR": str(tmp_path / "state")}  # this test's e-stop latch
        with open(tmp_path / f"{log_name or executable}.log", "w") as log:  # the child keeps its own descriptor
            p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        procs.append(p)
        return p

    yield _launch
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
