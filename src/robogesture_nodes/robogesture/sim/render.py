"""Offscreen rendering of robot poses and trajectories (PNG, MP4 with optional audio).

The GL backend comes from ``MUJOCO_GL``; when it is unset, importing this module sets it to ``egl``
(if libEGL is installed) or else ``osmesa`` (both work on CPU-only machines through Mesa). MuJoCo
fixes its backend when it is first imported, so import this module before mujoco when relying on
that choice.

Speed: shadows and reflections off and few MSAA samples by default (``quality="fast"``, about
100 fps at 640x480 on these CPUs); ``quality="pretty"`` turns shadows on for documentation images.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
import weakref
from collections.abc import Iterable
from pathlib import Path

import numpy as np

_BACKENDS = {"egl": "EGL", "osmesa": "OSMesa"}  # MUJOCO_GL value -> shared library it needs


def _choose_backend() -> str | None:
    """Set MUJOCO_GL when unset: egl if libEGL is present, else osmesa. MuJoCo reads it at import."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    import ctypes.util

    for backend, lib in _BACKENDS.items():
        if ctypes.util.find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    return None


_BACKEND = _choose_backend() if "mujoco" not in sys.modules else os.environ.get("MUJOCO_GL")
# GL contexts still open at interpreter exit are closed before MuJoCo's own exit handler tears the
# display down (a context freed later by the garbage collector raises noisy EGL errors). The handler
# is registered after mujoco's (atexit runs last-registered first).
_LIVE: weakref.WeakSet = weakref.WeakSet()
_EXIT_HOOKED = False


def _close_all() -> None:
    for r in list(_LIVE):
        try:
            r.close()
        except Exception:  # noqa: BLE001 - at exit: a context half torn down may raise anything
            pass


class RenderError(RuntimeError):
    """No usable offscreen GL backend, or a bad render request."""


def _make_context_renderer(model, width: int, height: int):
    import mujoco

    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:
        raise RenderError(
            f"cannot create an offscreen OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {exc}. "
            "Install Mesa EGL (libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1) or OSMesa (libosmesa6) and set "
            "MUJOCO_GL=egl or osmesa before mujoco is first imported."
        ) from exc
    global _EXIT_HOOKED
    if not _EXIT_HOOKED:
        atexit.register(_close_all)
        _EXIT_HOOKED = True
    _LIVE.add(renderer)
    return renderer


class Renderer:
    """Offscreen renderer of the committed G1 + BrainCo model.

    Parameters
    ----------
    width, height:
        Frame size in pixels (mp4 needs even sizes; multiples of 16 avoid rescaling).
    camera:
        A camera name of the MJCF (``front34``, ``front``, ``side``, ``hands``), or a free camera as a
        dict ``{"lookat": (x, y, z), "distance": m, "azimuth": deg, "elevation": deg}``.
    quality:
        ``"fast"`` (no shadows/reflections, no MSAA) or ``"pretty"`` (shadows, 4x MSAA).
    cfg:
        A RobotConfig (default: ``RobotConfig.load()``).
    """

    def __init__(
        self, width: int = 640, height: int = 480, camera: str = "front34", quality: str = "fast", cfg=None
    ) -> None:
        if quality not in ("fast", "pretty"):
            raise ValueError(f"quality must be 'fast' or 'pretty', got {quality!r}")
        if width <= 0 or height <= 0:
            raise ValueError(f"bad frame size {width}x{height}")
        from robogesture.robot import RobotConfig

        self.cfg = cfg or RobotConfig.load()
        robot = self.cfg.mujoco_model()
        import mujoco

        self._mj = mujoco
        self.model = robot.model
        self.robot = robot
        self.model.vis.quality.offsamples = 0 if quality == "fast" else 4
        gw, gh = self.model.vis.global_.offwidth, self.model.vis.global_.offheight
        if width > gw or height > gh:
            raise ValueError(f"frame {width}x{height} exceeds the model's offscreen buffer {gw}x{gh}")
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self._renderer = _make_context_renderer(self.model, width, height)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = quality == "pretty"
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = True
        self._option = mujoco.MjvOption()
        self.camera = camera

    @property
    def camera(self):
        return self._camera

    @camera.setter
    def camera(self, camera) -> None:
        mujoco = self._mj
        if isinstance(camera, dict):
            free = mujoco.MjvCamera()
            free.type = mujoco.mjtCamera.mjCAMERA_FREE
            try:
                free.lookat[:] = camera["lookat"]
                free.distance = float(camera["distance"])
                free.azimuth = float(camera.get("azimuth", 150.0))
                free.elevation = float(camera.get("elevation", -15.0))
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"bad free camera {camera!r}: {exc}") from exc
            self._camera = free
            return
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, str(camera)) < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise ValueError(f"unknown camera {camera!r}; the model has {names}")
        self._camera = str(camera)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ frames
    def _check_pose(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.cfg.dim,):
            raise ValueError(f"pose must have shape ({self.cfg.dim},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("pose contains NaN/Inf")
        return q

    def render_pose(self, q: np.ndarray, label: str | None = None) -> np.ndarray:
        """Render config-order joint positions ``q`` (D,) to an (H, W, 3) uint8 image."""
        q = self._check_pose(q)
        self.robot.set_q(self.data, q)
        self._mj.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera, scene_option=self._option)
        img = self._renderer.render().copy()
        return draw_label(img, label) if label else img

    def render_frames(self, Q: np.ndarray, labels: Iterable[str | None] | None = None):
        """Yield one frame per row of ``Q`` (N, D)."""
        Q = np.asarray(Q, dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.cfg.dim:
            raise ValueError(f"trajectory must have shape (N, {self.cfg.dim}), got {Q.shape}")
        labels = list(labels) if labels is not None else [None] * len(Q)
        for q, lab in zip(Q, labels):
            yield self.render_pose(q, label=lab)

    def save_png(self, q: np.ndarray, path: str | Path, label: str | None = None) -> Path:
        return save_png(self.render_pose(q, label=label), path)

    def render_trajectory(
        self,
        Q: np.ndarray,
        fps: float,
        out: str | Path,
        audio: tuple[np.ndarray, int] | None = None,
        labels: Iterable[str | None] | None = None,
        progress: bool = False,
    ) -> Path:
        """Write ``Q`` (N, D) as an H.264 mp4 at ``fps``; mux ``audio=(samples, sr)`` as AAC if given."""
        if not fps or fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        Q = np.asarray(Q, dtype=np.float64)
        if Q.ndim != 2 or len(Q) == 0:
            raise ValueError(f"trajectory must be a non-empty (N, D) array, got shape {Q.shape}")
        frames = self.render_frames(Q, labels)
        if progress:
            from tqdm import tqdm

            frames = tqdm(frames, total=len(Q), desc="render", unit="frame")
        return write_mp4(frames, fps, out, audio=audio)


# ---------------------------------------------------------------------------------------------- files
def save_png(img: np.ndarray, path: str | Path) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.asarray(img, dtype=np.uint8))
    return path


def write_mp4(frames: Iterable[np.ndarray], fps: float, out: str | Path, audio=None) -> Path:
    """Encode frames (H, W, 3 uint8) with libx264/yuv420p; optionally mux (samples, sr) as AAC."""
    import imageio.v2 as imageio

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        video = out if audio is None else Path(tmp) / "video.mp4"
        writer = imageio.get_writer(
            video,
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=16,
            ffmpeg_log_level="error",
            output_params=["-preset", "veryfast", "-crf", "20"],
        )
        n = 0
        try:
            for frame in frames:
                writer.append_data(np.asarray(frame, dtype=np.uint8))
                n += 1
        finally:
            writer.close()
        if n == 0:
            raise RenderError("no frames to write")
        if audio is not None:
            mux_audio(video, audio, out, Path(tmp))
    return out


def mux_audio(video: Path, audio: tuple[np.ndarray, int], out: Path, tmp: Path) -> None:
    """Copy ``video``'s H.264 stream and add ``audio`` as an AAC track into ``out``."""
    import imageio_ffmpeg
    import soundfile as sf

    samples, sr = audio
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim not in (1, 2) or samples.size == 0 or int(sr) <= 0:
        raise ValueError("audio must be (samples, sample_rate) with 1-D or (N, channels) samples")
    samples = np.nan_to_num(np.clip(samples, -1.0, 1.0))
    wav = tmp / "audio.wav"
    sf.write(wav, samples, int(sr), subtype="PCM_16")
    cmd = [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-y",
        "-loglevel",
        "error",
        "-i",
        str(video),
        "-i",
        str(wav),
        "-map",
        "0:v:0",
        "-map",
        "1:a:0",
        "-c:v",
        "copy",
        "-c:a",
        "aac",
        "-b:a",
        "128k",
        str(out),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RenderError(f"ffmpeg could not mux the audio: {res.stderr.strip()[-500:]}")


def draw_label(img: np.ndarray, text: str) -> np.ndarray:
    """Burn ``text`` into the top-left corner of ``img`` (white on a dark box)."""
    from PIL import Image, ImageDraw, ImageFont

    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    try:
        font = ImageFont.load_default(size=max(12, img.shape[0] // 28))
    except TypeError:  # older Pillow without sized default font
        font = ImageFont.load_default()
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(20, 22, 26))
    draw.text((8, 6), text, fill=(245, 245, 245), font=font)
    return np.asarray(pil)


def bench_render(quick: bool = False) -> dict:
    """``robogesture bench`` component: 640x480 fast-quality frames of a moving pose (ms, fps)."""
    import time

    from robogesture.timing import summarize_ms

    with Renderer(640, 480, quality="fast") as r:
        cfg = r.cfg
        n = 30 if quick else 200
        phase = np.linspace(0, 2 * np.pi, n)
        Q = np.repeat(cfg.rest[None], n, axis=0)
        Q[:, cfg.index("left_shoulder_pitch")] = -0.6 + 0.5 * np.sin(phase)
        Q[:, cfg.index("right_elbow")] = 0.6 + 0.4 * np.cos(phase)
        for q in Q[:5]:
            r.render_pose(q)
        samples = []
        for q in Q:
            t0 = time.perf_counter()
            r.render_pose(q)
            samples.append((time.perf_counter() - t0) * 1e3)
    ms = summarize_ms(samples)
    return {
        "per_frame_ms": ms,
        "fps_median": 1e3 / ms["median"],
        "size": "640x480",
        "quality": "fast",
        "backend": os.environ.get("MUJOCO_GL", ""),
    }
