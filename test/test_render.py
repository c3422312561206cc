"""Offscreen rendering: real frames, real mp4 files (with and without an AAC track), the CLI."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from robogesture.robot import RobotConfig
from robogesture.sim.render import Renderer

W, H = 320, 240


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def renderer(cfg):
    with Renderer(W, H, camera="front34", cfg=cfg) as r:
        yield r


def ffmpeg_info(path) -> str:
    import imageio_ffmpeg

    res = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True
    )
    return res.stderr


def test_frame_shows_the_robot(cfg, renderer):
    img = renderer.render_pose(cfg.rest)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert img.std() > 20
    centre = img[H // 3 : H // 2, 2 * W // 5 : 3 * W // 5].astype(float)  # the torso
    sky = img[:8, :8].astype(float)
    assert np.abs(centre.mean(axis=(0, 1)) - sky.mean(axis=(0, 1))).max() > 25
    # a different pose changes the picture much more than re-rendering the same pose does
    raised = cfg.rest.copy()
    raised[cfg.index("left_shoulder_pitch")] = -1.5
    moved = np.abs(renderer.render_pose(raised).astype(int) - img).mean()
    same = np.abs(renderer.render_pose(cfg.rest).astype(int) - img).mean()
    assert moved > 1.0 and same < 0.2 * moved


def test_label_and_bad_input(cfg, renderer):
    plain = renderer.render_pose(cfg.rest)
    labelled = renderer.render_pose(cfg.rest, label="beat")
    assert np.abs(labelled[:30, :80].astype(int) - plain[:30, :80]).sum() > 0
    assert np.abs(labelled[H // 2 :].astype(int) - plain[H // 2 :]).mean() < 0.5
    bad = cfg.rest.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError):
        renderer.render_pose(bad)
    with pytest.raises(ValueError):
        renderer.render_pose(np.zeros(40))
    with pytest.raises(ValueError):
        renderer.camera = "no_such_camera"


def test_png_and_mp4(cfg, renderer, tmp_path):
    import imageio.v3 as iio

    png = renderer.save_png(cfg.rest, tmp_path / "rest.png")
    assert iio.imread(png).shape == (H, W, 3)
    n = 12
    Q = np.repeat(cfg.rest[None], n, axis=0)
    Q[:, cfg.index("right_elbow")] = np.linspace(0.2, 1.5, n)
    out = renderer.render_trajectory(Q, 30, tmp_path / "clip.mp4")
    frames = iio.imread(out, plugin="pyav") if _has_pyav() else np.stack(list(_imageio_frames(out)))
    assert frames.shape[0] == n and frames.shape[1:] == (H, W, 3)
    info = ffmpeg_info(out)
    assert "h264" in info and "yuv420p" in info and "Audio" not in info


def test_mp4_with_audio_track(cfg, renderer, tmp_path):
    sr = 16000
    t = np.arange(int(0.5 * sr)) / sr
    tone = 0.3 * np.sin(2 * np.pi * 440 * t).astype(np.float32)
    Q = np.repeat(cfg.rest[None], 15, axis=0)
    out = renderer.render_trajectory(Q, 30, tmp_path / "av.mp4", audio=(tone, sr))
    info = ffmpeg_info(out)
    assert re.search(r"Audio: aac", info), info
    assert re.search(r"Video: h264", info), info
    assert len(list(_imageio_frames(out))) == 15


def test_cli_render(cfg, tmp_path):
    import soundfile as sf

    from robogesture.cli import main

    assert main(["render", "--pose", "rest", "--out", str(tmp_path / "p.png"), "--size", "160x120"]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    motion = np.repeat(cfg.rest[None], 6, axis=0)
    np.save(tmp_path / "m.npy", motion)
    sf.write(tmp_path / "a.wav", np.zeros(3200, np.float32), 16000)
    rc = main(
        [
            "render",
            "--motion",
            str(tmp_path / "m.npy"),
            "--fps",
            "30",
            "--out",
            str(tmp_path / "m.mp4"),
            "--audio",
            str(tmp_path / "a.wav"),
            "--size",
            "160x128",
        ]
    )
    assert rc == 0 and "Audio: aac" in ffmpeg_info(tmp_path / "m.mp4")
    np.save(tmp_path / "bad.npy", np.zeros((4, 7)))
    assert main(["render", "--motion", str(tmp_path / "bad.npy"), "--out", str(tmp_path / "b.mp4")]) == 2
    assert main(["render", "--pose", "rest", "--out", str(tmp_path / "x.gif")]) == 2


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401 - imported only to learn whether PyAV is installed

        return True
    except ImportError:
        return False


def _imageio_frames(path):
    import imageio.v2 as imageio

    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        yield from reader
    finally:
        reader.close()
