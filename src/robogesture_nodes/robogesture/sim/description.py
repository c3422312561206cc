"""MJCF for the G1 upper body + BrainCo hands, generated from ``config/robot.yaml``.

The generated file is committed (``description/g1_brainco.xml``, installed with the package) so the
sim, the filter and the renderer load the same model; a test checks it equals the generator output.

    python -m robogesture.sim.description --write     # regenerate after editing robot.yaml
    python -m robogesture.sim.description --check     # exit 1 if the committed file is stale

Conventions (docs/ROBOT_MODEL.md): pelvis fixed to the world; ``left_*`` bodies of robot.yaml are
mirrored into ``right_*`` (y -> -y, quaternion (w, x, y, z) -> (w, -x, y, -z)); arm joint axes stay,
hand joint axes flip their x/z components so positive angles close both hands. Every joint has a
``motor`` actuator of the same name (ctrlrange = effort limit) listed in config order: the sim applies
its PD torques itself. All geoms have contype = conaffinity = 0: MuJoCo generates no contacts (the
robot never touches anything with the pelvis fixed, and self-collision is the filter's job, measured
with ``mj_geomDistance`` on the pair set of ``robogesture.collision``).
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from robogesture.robot import HAND_GROUPS, RobotConfig, joint_kind

# joint user data columns (model.jnt_user): velocity limit, kp, kd, rest
JOINT_USER_FIELDS = ("vel_limit", "kp", "kd", "rest")
# geom user data (model.geom_user[:, 0]): the collision part of a geom; 0 = visual only, never checked
GEOM_PARTS = {"visual": 0, "body": 1, "hand": 2, "finger": 3}

MATERIALS = {  # name: rgba, specular, shininess
    "white": ("0.88 0.89 0.91 1", 0.35, 0.4),
    "grey": ("0.62 0.64 0.67 1", 0.3, 0.4),
    "dark": ("0.16 0.17 0.19 1", 0.4, 0.5),
    "visor": ("0.05 0.06 0.08 1", 0.8, 0.9),
    "hand": ("0.2 0.21 0.23 1", 0.25, 0.3),
    "tip": ("0.3 0.31 0.34 1", 0.2, 0.3),
}

# fixed world cameras: name -> (position, point looked at); the robot faces +x, its left is +y
CAMERAS = {
    "front34": ((1.2, 0.7, 1.25), (0.03, 0.0, 0.9)),  # front 3/4 on the whole upper body
    "front": ((1.45, 0.0, 1.05), (0.0, 0.0, 0.95)),
    "side": ((0.05, 1.45, 1.05), (0.05, 0.0, 0.95)),
    "hands": ((0.95, 0.4, 1.3), (0.2, 0.0, 1.12)),  # closer, on the gesture space in front of the chest
}


def _camera_xyaxes(pos, target) -> list[float]:
    """MJCF xyaxes of a camera at ``pos`` looking at ``target`` with the world z axis up."""
    f = [t - p for t, p in zip(target, pos)]
    n = math.sqrt(sum(c * c for c in f))
    f = [c / n for c in f]
    x = [f[1], -f[0], 0.0]  # f x z
    n = math.hypot(x[0], x[1])
    x = [c / n for c in x]
    y = [x[1] * f[2] - x[2] * f[1], x[2] * f[0] - x[0] * f[2], x[0] * f[1] - x[1] * f[0]]  # x x f
    return x + y


def model_path() -> Path:
    """The committed MJCF inside the installed package."""
    return Path(__file__).resolve().parent / "description" / "g1_brainco.xml"


# ---------------------------------------------------------------------------------------------- helpers
def _fmt(values) -> str:
    if isinstance(values, (int, float)):
        values = [values]
    out = []
    for v in values:
        v = float(v)
        s = f"{v:.7g}"
        if s in ("-0", "-0.0"):
            s = "0"
        out.append(s)
    return " ".join(out)


def _mirror_name(name: str) -> str:
    return "right_" + name[len("left_") :] if name.startswith("left_") else name


def _mirror_vec(v):
    return [v[0], -v[1], v[2]]


def _mirror_quat(q):
    return [q[0], -q[1], q[2], -q[3]]


def _mirror_body(body: dict, hand_joints: set[str]) -> dict:
    m = copy.deepcopy(body)
    m["name"] = _mirror_name(body["name"])
    m["parent"] = _mirror_name(body["parent"])
    m["pos"] = body.get("right_pos") or _mirror_vec(body.get("pos", [0, 0, 0]))
    if "quat" in body:
        m["quat"] = _mirror_quat(body["quat"])
    if "joint" in body:
        m["joint"] = _mirror_name(body["joint"])
        ax = body.get("axis", [0, 0, 1])
        # hands: flip x/z so positive closes on both sides; arms: Unitree keeps the axes
        m["axis"] = [-ax[0], ax[1], -ax[2]] if body["joint"] in hand_joints else list(ax)
    for g in m.get("geoms", []):
        g["name"] = _mirror_name(g["name"])
        if "pos" in g:
            g["pos"] = _mirror_vec(g["pos"])
        if "fromto" in g:
            f = g["fromto"]
            g["fromto"] = _mirror_vec(f[:3]) + _mirror_vec(f[3:])
        if "quat" in g:
            g["quat"] = _mirror_quat(g["quat"])
    for s in m.get("sites", []):
        s["name"] = _mirror_name(s["name"])
        s["pos"] = _mirror_vec(s["pos"])
    return m


def _volume(g: dict) -> float:
    s = g["size"]
    if g["type"] == "box":
        return 8.0 * s[0] * s[1] * s[2]
    if g["type"] == "sphere":
        return 4.0 / 3.0 * math.pi * s[0] ** 3
    if g["type"] == "capsule":
        if "fromto" in g:
            f = g["fromto"]
            length = math.dist(f[:3], f[3:])
        else:
            length = 2.0 * s[1]
        return math.pi * s[0] ** 2 * length + 4.0 / 3.0 * math.pi * s[0] ** 3
    if g["type"] == "cylinder":
        return math.pi * s[0] ** 2 * 2.0 * s[1]
    raise ValueError(f"geom {g['name']}: unsupported type {g['type']!r}")


def expand_bodies(cfg: RobotConfig) -> list[dict]:
    """robot.yaml bodies plus the mirrored right side, in emission order."""
    bodies = cfg.description.get("bodies")
    if not bodies:
        raise ValueError("robot.yaml has no description.bodies")
    hand_joints = {n for n, g in zip(cfg.joint_names, cfg.groups) if g in HAND_GROUPS}
    left = [b for b in bodies if b["name"].startswith("left_")]
    return list(bodies) + [_mirror_body(b, hand_joints) for b in left]


# ---------------------------------------------------------------------------------------------- MJCF
def generate_mjcf(cfg: RobotConfig) -> str:
    """The MJCF text for ``cfg`` (deterministic: same config, same bytes)."""
    desc = cfg.description
    bodies = expand_bodies(cfg)
    names = [b["name"] for b in bodies]
    if len(set(names)) != len(names):
        raise ValueError("duplicate body names after mirroring")
    joint_of_body = {b["joint"]: b for b in bodies if "joint" in b}
    missing = [j for j in cfg.joint_names if j not in joint_of_body]
    extra = [j for j in joint_of_body if j not in cfg.joint_names]
    if missing or extra:
        raise ValueError(f"description/joint table mismatch: missing bodies for {missing}, unknown {extra}")
    dyn = desc.get("joint_dynamics", {})

    root = ET.Element("mujoco", model="g1_brainco_upper_body")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(
        root, "option", timestep=_fmt(desc.get("timestep", 0.002)), integrator="implicitfast", gravity="0 0 -9.81"
    )
    ET.SubElement(root, "size", nuser_jnt=str(len(JOINT_USER_FIELDS)), nuser_geom="1")
    # scene statistics fixed to the upper body so the shadow map concentrates where the robot is
    ET.SubElement(root, "statistic", center="0.1 0 0.9", extent="1.0", meansize="0.05")
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "global", offwidth="1920", offheight="1080", azimuth="150", elevation="-15")
    ET.SubElement(vis, "quality", shadowsize="4096", offsamples="4")
    ET.SubElement(vis, "headlight", ambient="0.3 0.3 0.3", diffuse="0.45 0.45 0.45", specular="0.1 0.1 0.1")
    ET.SubElement(vis, "map", znear="0.01", shadowclip="1.0", shadowscale="0.6")

    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.93 0.95 0.97",
        rgb2="0.68 0.72 0.78",
        width="256",
        height="256",
    )
    ET.SubElement(
        asset,
        "texture",
        name="checker",
        type="2d",
        builtin="checker",
        rgb1="0.86 0.87 0.89",
        rgb2="0.76 0.78 0.81",
        width="512",
        height="512",
    )
    ET.SubElement(asset, "material", name="floor", texture="checker", texrepeat="6 6", reflectance="0")
    for mname, (rgba, spec, shin) in MATERIALS.items():
        ET.SubElement(asset, "material", name=mname, rgba=rgba, specular=_fmt(spec), shininess=_fmt(shin))

    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", condim="1")
    ET.SubElement(default, "site", size="0.004", rgba="1 0.3 0.1 0", group="4")
    d_vis = ET.SubElement(default, "default", {"class": "visual"})
    ET.SubElement(d_vis, "geom", group="2", density="0")
    d_col = ET.SubElement(default, "default", {"class": "collision"})
    ET.SubElement(d_col, "geom", group="0")

    world = ET.SubElement(root, "worldbody")
    ET.SubElement(
        world,
        "light",
        name="key",
        pos="2.0 1.2 2.6",
        dir="-0.6 -0.35 -0.72",
        directional="true",
        castshadow="true",
        diffuse="0.55 0.55 0.55",
        specular="0.2 0.2 0.2",
    )
    ET.SubElement(
        world,
        "light",
        name="fill",
        pos="-1 -1.5 2.5",
        dir="0.4 0.6 -0.6",
        directional="true",
        castshadow="false",
        diffuse="0.25 0.25 0.27",
        specular="0 0 0",
    )
    ET.SubElement(world, "geom", name="floor", type="plane", size="0 0 0.05", material="floor", group="2")
    for cname, (pos, target) in CAMERAS.items():
        ET.SubElement(world, "camera", name=cname, pos=_fmt(pos), xyaxes=_fmt(_camera_xyaxes(pos, target)), fovy="40")

    children: dict[str, list[dict]] = {}
    for b in bodies:
        children.setdefault(b["parent"], []).append(b)
    if "world" not in children:
        raise ValueError("no body has parent 'world'")

    def emit(parent_el: ET.Element, body: dict) -> None:
        attrs = {"name": body["name"], "pos": _fmt(body.get("pos", [0, 0, 0]))}
        if "quat" in body:
            attrs["quat"] = _fmt(body["quat"])
        el = ET.SubElement(parent_el, "body", attrs)
        geoms = body.get("geoms", [])
        col = [g for g in geoms if g["part"] != "visual"]
        mass = float(body.get("mass", 0.0))
        if mass > 0 and not col:
            ET.SubElement(el, "inertial", pos="0 0 0", mass=_fmt(mass), diaginertia=_fmt([mass * 1e-3] * 3))
        if "joint" in body:
            j = cfg.index(body["joint"])
            jd = dyn.get(joint_kind(cfg.groups[j]), {})
            user = [cfg.vel_limit[j], cfg.kp[j], cfg.kd[j], cfg.rest[j]]
            ET.SubElement(
                el,
                "joint",
                name=body["joint"],
                type="hinge",
                axis=_fmt(body.get("axis", [0, 0, 1])),
                range=_fmt([cfg.lower[j], cfg.upper[j]]),
                actuatorfrcrange=_fmt([-cfg.effort[j], cfg.effort[j]]),
                damping=_fmt(jd.get("damping", 0.0)),
                armature=_fmt(jd.get("armature", 0.0)),
                user=_fmt(user),
            )
        total_vol = sum(_volume(g) for g in col)
        for g in geoms:
            ga = {"name": g["name"], "type": g["type"], "size": _fmt(g["size"])}
            for key in ("pos", "quat", "fromto"):
                if key in g:
                    ga[key] = _fmt(g[key])
            ga["material"] = g.get("mat", "white")
            if g["part"] not in GEOM_PARTS:
                raise ValueError(f"geom {g['name']}: part must be one of {sorted(GEOM_PARTS)}")
            if g["part"] == "visual":
                ga["class"] = "visual"
            else:
                ga["class"] = "collision"
                ga["user"] = str(GEOM_PARTS[g["part"]])
                ga["mass"] = _fmt(mass * _volume(g) / total_vol if mass > 0 else 0.0)
            ET.SubElement(el, "geom", ga)
        for s in body.get("sites", []):
            ET.SubElement(el, "site", name=s["name"], pos=_fmt(s["pos"]))
        for child in children.get(body["name"], []):
            emit(el, child)

    for b in children["world"]:
        emit(world, b)

    act = ET.SubElement(root, "actuator")
    for i, name in enumerate(cfg.joint_names):
        e = cfg.effort[i]
        ET.SubElement(act, "motor", name=name, joint=name, ctrlrange=_fmt([-e, e]), gear="1")

    ET.indent(root, space="  ")
    header = (
        # no double hyphen inside an XML comment (strict parsers refuse it): "write mode", not the flag
        "<!-- GENERATED by robogesture.sim.description (write mode) from config/robot.yaml.\n"
        "     Do not edit by hand: edit robot.yaml and regenerate (see docs/ROBOT_MODEL.md). -->\n"
    )
    return header + ET.tostring(root, encoding="unicode") + "\n"


def generated_file_main(prog: str, what: str, generate, path: Path, argv: list[str] | None = None) -> int:
    """The CLI of a file generated from robot.yaml and committed (the MJCF, the URDF): ``--write``
    it, ``--check`` that the committed one is up to date (exit 1 if stale), or print it."""
    p = argparse.ArgumentParser(prog=prog, description=f"the {what}, generated from config/robot.yaml")
    p.add_argument("--config", type=Path, default=None, help="robot.yaml (default: config/robot.yaml)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help=f"write the committed {what}")
    g.add_argument("--check", action="store_true", help=f"exit 1 if the committed {what} is stale")
    args = p.parse_args(argv)
    text = generate(RobotConfig.load(args.config))
    if args.write:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}", file=sys.stderr)
    elif args.check:
        if not path.is_file() or path.read_text() != text:
            print(f"{path} is stale: run {prog} --write", file=sys.stderr)
            return 1
        print(f"{path} is up to date", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def main(argv: list[str] | None = None) -> int:
    return generated_file_main("python -m robogesture.sim.description", "MJCF", generate_mjcf, model_path(), argv)


if __name__ == "__main__":
    sys.exit(main())
