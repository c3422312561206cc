"""The Foxglove layout of the live view, generated from robot.yaml: ``config/foxglove_layout.json``.

In the Foxglove app (or Lichtblick): Layouts -> Import from file -> config/foxglove_layout.json,
then Open connection -> Foxglove WebSocket ``ws://127.0.0.1:8765``. The file is in the format the
app exports (``configById`` + the ``layout`` tree of panel ids), so it imports as it is:

- **3D** (``3D!robot``): a grid on ``world`` and a URDF layer fed by /robot_description, posed by
  the foxglove node's /tf (no joint-states control mode: the node computes the transforms).
- **Joint commands** (a Tab panel): /robot/joint_cmd positions, one plot per group (left arm,
  right arm, waist, the hands' proximal joints), one line per joint, by name
  (``/robot/joint_cmd.joints[:]{name=="left_elbow_joint"}.position``, so joint order does not matter).
- **Speech**: the audio envelope (/audio/level rms, peak) and the aligner's beat (/gesture/beat
  onset and speed), on their audio-time stamps.
- **Class**: the aligner's label over time (State Transitions), its confidence (Plot), and the
  latest /gesture/class message with its top-k (Raw Messages).
- **Diagnostics**: every node's /diagnostics (Diagnostics Summary).

The committed file equals :func:`layout` (test_foxglove.py checks it):

    python -m robogesture.foxglove_layout --write     # after changing robot.yaml's joints or this file
    python -m robogesture.foxglove_layout --check     # exit 1 if the committed file is stale
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from robogesture import live_view as lv
from robogesture.paths import config_dir
from robogesture.robot import RobotConfig

FILE_NAME = "foxglove_layout.json"
PLOT_WINDOW_S = 10.0  # s of history the live plots show


def layout_path() -> Path:
    return config_dir() / FILE_NAME


def _series(value: str, label: str, timestamps: str = "receiveTime") -> dict:
    return {"value": value, "enabled": True, "timestampMethod": timestamps, "label": label}


def _plot(title: str, series: list[dict], y_min: float | None = None, y_max: float | None = None) -> dict:
    config = {
        "foxglovePanelTitle": title,
        "paths": series,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": True,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "followingViewWidth": PLOT_WINDOW_S,
        "sidebarDimension": 240,
    }
    if y_min is not None:
        config["minYValue"] = y_min
    if y_max is not None:
        config["maxYValue"] = y_max
    return config


def _joint_plot(title: str, ros_names: list[str], short: list[str]) -> dict:
    series = [_series(f'{lv.JOINT_CMD}.joints[:]{{name=="{n}"}}.position', s) for n, s in zip(ros_names, short)]
    return _plot(f"{title}: /robot/joint_cmd (rad)", series)


def _split(direction: str, first, second, percent: float) -> dict:
    return {"direction": direction, "first": first, "second": second, "splitPercentage": percent}


def joint_groups(cfg: RobotConfig) -> list[tuple[str, str, list[str], list[str]]]:
    """(panel id, title, URDF joint names, short labels) for the joint-command plots."""
    out = []
    for key, title, groups, keep in (
        ("leftarm", "left arm", ("left_arm",), None),
        ("rightarm", "right arm", ("right_arm",), None),
        ("waist", "waist", ("waist",), None),
        ("hands", "hands (proximal)", ("left_hand", "right_hand"), ("_proximal", "_metacarpal")),
    ):
        idx = [
            i for i, g in enumerate(cfg.groups) if g in groups and (keep is None or cfg.joint_names[i].endswith(keep))
        ]
        out.append((f"Plot!{key}", title, [cfg.ros_joint_names[i] for i in idx], [cfg.joint_names[i] for i in idx]))
    return out


def layout(cfg: RobotConfig | None = None) -> dict:
    """The live view's layout (the Foxglove app's layout file format)."""
    cfg = cfg or RobotConfig.load()
    panels: dict[str, dict] = {}
    panels["3D!robot"] = {
        "cameraState": {
            "perspective": True,
            "distance": 2.2,
            "phi": 70.0,
            "thetaOffset": 45.0,
            "target": [0, 0, 0],
            "targetOffset": [0, 0, 1.0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.01,
            "far": 100,
        },
        "followMode": "follow-pose",
        "followTf": "world",
        "scene": {"transforms": {"showLabel": False, "axisSize": 0.04}},
        "transforms": {},
        "topics": {},
        "layers": {
            "grid": {
                "layerId": "foxglove.Grid",
                "instanceId": "grid",
                "visible": True,
                "frameId": "world",
                "size": 4,
                "divisions": 16,
                "lineWidth": 1,
                "color": "#248eff55",
                "position": [0, 0, 0],
                "rotation": [0, 0, 0],
                "order": 1,
            },
            "urdf": {
                "layerId": "foxglove.Urdf",
                "instanceId": "urdf",
                "visible": True,
                "label": "G1 + BrainCo (URDF from /robot_description)",
                "sourceType": "topic",
                "topic": lv.ROBOT_DESCRIPTION,
                "displayMode": "visual",
                "order": 2,
            },
        },
        "foxglovePanelTitle": "robot (URDF posed by /tf)",
    }
    groups = joint_groups(cfg)
    for pid, title, names, short in groups:
        panels[pid] = _joint_plot(title, names, short)
    panels["Tab!joints"] = {"activeTabIdx": 0, "tabs": [{"title": t, "layout": pid} for pid, t, _, _ in groups]}
    stamp = "headerStamp"
    panels["Plot!speech"] = _plot(
        "speech: audio envelope and the aligner's beat",
        [
            _series(f"{lv.AUDIO_LEVEL}.rms", "audio rms", stamp),
            _series(f"{lv.AUDIO_LEVEL}.peak", "audio peak", stamp),
            _series(f"{lv.BEAT}.onset", "beat: onset", stamp),
            _series(f"{lv.BEAT}.speed", "beat: speed", stamp),
        ],
        0.0,
        1.0,
    )
    panels["StateTransitions!class"] = {
        "foxglovePanelTitle": "aligner class",
        "isSynced": True,
        "paths": [_series(f"{lv.GESTURE_CLASS}.label", "class", stamp)],
    }
    panels["Plot!confidence"] = _plot(
        "aligner confidence", [_series(f"{lv.GESTURE_CLASS}.confidence", "confidence", stamp)], 0.0, 1.0
    )
    panels["RawMessages!class"] = {
        "topicPath": lv.GESTURE_CLASS,
        "diffEnabled": False,
        "diffMethod": "custom",
        "diffTopicPath": "",
        "showFullMessageForDiff": False,
        "expansion": "all",
    }
    panels["DiagnosticSummary!graph"] = {
        "topicToRender": lv.DIAGNOSTICS,
        "minLevel": 0,
        "pinnedIds": [],
        "hardwareIdFilter": "",
        "sortByLevel": True,
    }
    panels["Tab!status"] = {
        "activeTabIdx": 0,
        "tabs": [
            {"title": "diagnostics", "layout": "DiagnosticSummary!graph"},
            {"title": "class message", "layout": "RawMessages!class"},
        ],
    }
    tree = _split(
        "row",
        _split(
            "column",
            "3D!robot",
            _split("row", "Plot!speech", _split("column", "StateTransitions!class", "Plot!confidence", 50), 50),
            62,
        ),
        _split("column", "Tab!joints", "Tab!status", 58),
        55,
    )
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": tree,
    }


def layout_text(cfg: RobotConfig | None = None) -> str:
    return json.dumps(layout(cfg), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robogesture.foxglove_layout", description=__doc__.split("\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help=f"write config/{FILE_NAME}")
    mode.add_argument("--check", action="store_true", help=f"exit 1 if config/{FILE_NAME} is not the generated layout")
    args = ap.parse_args(argv)
    path, text = layout_path(), layout_text()
    if args.write:
        path.write_text(text)
        print(f"wrote {path}")
        return 0
    if not path.is_file() or path.read_text() != text:
        print(f"{path} is stale: python -m robogesture.foxglove_layout --write", file=sys.stderr)
        return 1
    print(f"{path} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
