"""A real virtual microphone: a PulseAudio null sink fed by pacat, read by MicrophoneSource.

The daemon runs with a private XDG_RUNTIME_DIR and HOME; the microphone (and the speaker) run in a
child process so PortAudio enumerates its devices after the daemon is up. The samples must arrive
intact (after a delay), and SpeakerPlayback must play into the sink with its playout delay.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

# starts a PulseAudio daemon and child processes, plays seconds of audio in real time: ~12 s
pytestmark = pytest.mark.slow

SR = 16000
ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import sys, time, numpy as np
from robogesture.audio.sources import MicrophoneSource
from robogesture.audio.playback import SpeakerPlayback
mode, out, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
# 100 ms blocks: slack for a busy 2-core machine
mic = MicrophoneSource(device="pulse", sample_rate=16000, channels=1, block_size=1600).start()
if not mic.first_callback.wait(15):
    print("NO_CALLBACK", flush=True); sys.exit(3)
speaker_at = float("nan")
if mode == "playback":
    sp = SpeakerPlayback(delay_s=float(sys.argv[4]), sample_rate=16000, device="pulse", clock=time.time,
                         block_size=1600)
    if not sp.start():
        print("NO_SPEAKER", sp.error, flush=True); sys.exit(4)
    sp.origin = time.time()
    burst = np.load(sys.argv[5])
    sp.play(burst, stamp=0.0)
    speaker_at = sp.origin + sp.delay_s
print("READY", flush=True)
blocks, t_end = [], time.time() + seconds
while time.time() < t_end:
    b = mic.read(timeout=0.2)
    if b is not None:
        blocks.append(b)
mic.close()
played = late = underflows = -1
if mode == "playback":
    sp.close()
    played, late, underflows = sp.stats["played_samples"], sp.stats["late_samples"], sp.stats["underflows"]
np.savez(out, samples=np.concatenate(blocks), t0=mic._t_start, speaker_at=speaker_at,
         overflows=mic.overflows, dropped=mic.dropped, played=played, late=late, underflows=underflows)
print("DONE", flush=True)
"""


@pytest.fixture
def pulse():
    if shutil.which("pulseaudio") is None or shutil.which("pacat") is None:
        pytest.skip("pulseaudio / pacat not installed (Debian: pulseaudio pulseaudio-utils)")
    run_dir = Path(tempfile.mkdtemp(prefix="rgpa"))  # short: the socket path must stay < 108 bytes
    env = dict(os.environ, XDG_RUNTIME_DIR=str(run_dir), HOME=str(run_dir))
    env.pop("PULSE_SERVER", None)
    cmd = [
        "pulseaudio",
        "-D",
        "-n",
        "--exit-idle-time=-1",
        "--log-target=stderr",
        "-L",
        "module-native-protocol-unix",
        "-L",
        f"module-null-sink sink_name=vspk rate={SR} channels=1",
        "-L",
        "module-always-sink",
    ]
    started = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=30)
    ready = False
    deadline = time.monotonic() + 10
    while started.returncode == 0 and time.monotonic() < deadline:
        if subprocess.run(["pactl", "info"], env=env, capture_output=True, timeout=10).returncode == 0:
            ready = True
            break
        time.sleep(0.1)
    if not ready:
        shutil.rmtree(run_dir, ignore_errors=True)
        pytest.skip(f"pulseaudio could not start: {started.stderr.strip()[-300:]}")
    env.update(
        PULSE_SERVER=f"unix:{run_dir}/pulse/native",
        PULSE_SOURCE="vspk.monitor",
        PULSE_SINK="vspk",
        PYTHONPATH=os.pathsep.join([str(ROOT / "src" / "robogesture_nodes"), os.environ.get("PYTHONPATH", "")]),
    )
    yield env, run_dir
    pid_file = run_dir / "pulse" / "pid"
    subprocess.run(["pulseaudio", "--kill"], env=env, capture_output=True, timeout=10)
    try:  # --kill removes the file when it works; it may vanish between a check and the read
        pid = pid_file.read_text().split()
    except FileNotFoundError:
        pid = []
    if pid and pid[0].isdigit():  # --kill did not work: end our daemon by its pid
        try:
            os.kill(int(pid[0]), 15)
        except ProcessLookupError:
            pass
    shutil.rmtree(run_dir, ignore_errors=True)


def _start_child(env, *args: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    line = p.stdout.readline().strip()
    if line != "READY":
        p.kill()
        _, err = p.communicate(timeout=10)
        pytest.fail(f"microphone child did not start: {line!r} {err[-800:]}")
    return p


def _finish_child(p: subprocess.Popen, out: Path) -> dict:
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err[-800:]
    return dict(np.load(out))


def _lag(recorded: np.ndarray, ref: np.ndarray) -> int:
    n = int(2 ** np.ceil(np.log2(recorded.size + ref.size)))
    xc = np.fft.irfft(np.fft.rfft(recorded, n) * np.conj(np.fft.rfft(ref, n)), n)
    return int(np.argmax(xc[: recorded.size]))


def _test_signal(seconds: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(4)
    t = np.arange(int(SR * seconds)) / SR
    chirp = 0.3 * np.sin(2 * np.pi * (200 + 900 * t) * t)
    return (chirp + 0.05 * rng.standard_normal(t.size)).astype(np.float32)


def test_samples_from_a_virtual_microphone_arrive_intact(pulse, tmp_path):
    env, _ = pulse
    ref = _test_signal(2.0)
    raw = tmp_path / "ref.f32"
    # PulseAudio drops the first few ms of a new playback stream (~8 ms measured here): lead in
    # with silence so that only silence is lost, then every sample of the signal must arrive
    np.concatenate([np.zeros(SR // 4, np.float32), ref]).tofile(raw)
    out = tmp_path / "rec.npz"
    child = _start_child(env, "record", str(out), "4.0")
    subprocess.run(
        [
            "pacat",
            "--playback",
            "--device=vspk",
            "--format=float32le",
            f"--rate={SR}",
            "--channels=1",
            "--raw",
            str(raw),
        ],
        env=env,
        check=True,
        timeout=30,
    )
    rec = _finish_child(child, out)
    x = rec["samples"].astype(np.float32)
    lag = _lag(x, ref)
    assert lag + ref.size <= x.size, "the whole clip arrived"
    seg = x[lag : lag + ref.size]
    # the null sink stores 16-bit samples: allow their quantisation, nothing more
    assert np.max(np.abs(seg - ref)) < 2e-3
    assert np.corrcoef(seg, ref)[0, 1] > 0.9999
    assert int(rec["dropped"]) == 0


def test_speaker_playback_plays_into_the_sink_after_the_playout_delay(pulse, tmp_path):
    env, _ = pulse
    delay = 0.8
    burst = _test_signal(0.5)
    np.save(tmp_path / "burst.npy", burst)
    out = tmp_path / "rec.npz"
    child = _start_child(env, "playback", str(out), "4.0", str(delay), str(tmp_path / "burst.npy"))
    rec = _finish_child(child, out)
    assert int(rec["played"]) == burst.size and int(rec["late"]) == 0, (rec["played"], rec["late"])
    x = rec["samples"].astype(np.float32)
    lag = _lag(x, burst)
    seg = x[lag : lag + burst.size]
    assert seg.size == burst.size and np.corrcoef(seg, burst)[0, 1] > 0.999, "the burst was played intact"
    heard_at = float(rec["t0"]) + lag / SR
    print(f"playout delay {delay} s: burst heard {heard_at - float(rec['speaker_at']) + delay:.3f} s after scheduling")
    # on the microphone's clock the burst arrives about `delay` after it was scheduled; the
    # tolerance covers PulseAudio's buffering on both sides
    assert abs(heard_at - float(rec["speaker_at"])) < 0.3
