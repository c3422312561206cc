"""A node's parameters described once, as a dataclass (ROS-free).

Each field is one parameter: its type is the field's (bool, int, float or str), its default,
description, range and choices come from :func:`param`::

    @dataclass(frozen=True)
    class ExampleParams:
        rate: float = param(200.0, "Hz", lo=0.0, lo_open=True)
        mode: str = param("linear", "interpolation", choices=("linear", "cubic"))
        vel_scale: float = param(1.0, "fraction of the caps", lo=0.0, hi=1.0, lo_open=True, runtime=True)
        unitree: UnitreeParams = field(default_factory=UnitreeParams)  # parameters unitree.*

A nested dataclass field is a group: its parameters are named ``<field>.<name>``. Besides the four
scalar types a parameter may be a list: ``Strings`` (a list of strings), ``Floats`` (a list of
floats; ``lo`` / ``hi`` bound every element) or ``StringOrList`` (one string or a list of them, as a
file path or several; ROS declares it with dynamic typing since no static type is both). A list's
value is a tuple (the dataclasses are frozen). Parameters are read-only unless ``runtime=True``: a node must apply a
run-time one when it changes (the ROS side,
``robogesture_nodes.params``, declares them with these descriptors and refuses the rest).

:func:`load_params` reads a node's ROS params file (``<node>: ros__parameters:``) into the same
dataclass for offline tools, with the checks a ROS node makes at start.
"""

from __future__ import annotations

import array
import dataclasses
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from robogesture.config_files import ros_parameters

T = TypeVar("T")
Strings = tuple[str, ...]  # a list of strings (ROS STRING_ARRAY)
Floats = tuple[float, ...]  # a list of floats (ROS DOUBLE_ARRAY; integers are taken as floats)
StringOrList = str | tuple[str, ...]  # one string or a list of strings (ROS: dynamic typing)
SCALARS = (bool, int, float, str)
TYPES = (*SCALARS, Strings, Floats, StringOrList)
_ELEMENT = {Strings: str, Floats: float, StringOrList: str}  # the element type of each list type
_WORDS = {Strings: "a list of strings", Floats: "a list of floats", StringOrList: "a string or a list of strings"}


def param(
    default: bool | int | float | str | tuple,
    description: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] = (),
    runtime: bool = False,
) -> Any:
    """A dataclass field describing one parameter.

    ``lo`` / ``hi``: the inclusive range of a number, or of every element of a ``Floats`` list
    (``lo_open``: ``lo`` itself excluded); ``choices``: the values a string may take; ``runtime``: the node applies
    changes while it runs
    (otherwise the parameter is read-only: read once at start).
    """
    meta = {
        "description": description,
        "lo": lo,
        "hi": hi,
        "lo_open": lo_open,
        "choices": tuple(choices),
        "runtime": runtime,
    }
    return dataclasses.field(default=default, metadata={"param": meta})


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node: full name, Python type, default and what :func:`param` said."""

    name: str
    type: type
    default: Any
    description: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    runtime: bool = False

    @property
    def read_only(self) -> bool:
        return not self.runtime

    @property
    def element(self) -> type:
        """The type of one value: the type itself for a scalar, the element type of a list."""
        return _ELEMENT.get(self.type, self.type)

    @property
    def kind(self) -> str:
        """The type in words: "a float", "an int", "a list of floats"."""
        if self.type in _WORDS:
            return _WORDS[self.type]
        return f"{'an' if self.type is int else 'a'} {self.type.__name__}"

    @property
    def range(self) -> str:
        """The inclusive range in words, e.g. "[0, 1]" ("(0, 1]" with an open lower bound)."""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open else '['}{lo}, {hi}]"

    def constraints(self) -> str:
        """What :meth:`refuse` checks beyond the type and the inclusive range, in words."""
        parts = [f"one of {', '.join(repr(c) for c in self.choices)}"] if self.choices else []
        if self.type in _ELEMENT:  # a list: a ROS range applies to a scalar only, so the range is said here
            if self.element is float:
                parts.append("finite")
            if self.lo is not None or self.hi is not None:
                parts.append(f"in {self.range}")
            return f"every element {', '.join(parts)}" if parts else ""
        if self.lo_open:
            parts.append(f"> {self.lo:g}")
        if self.type is float:
            parts.append("finite")
        return "; ".join(parts)

    def refuse(self, value: Any) -> str | None:
        """Why ``value`` (already of this type and within [lo, hi]) is not allowed, or None.

        The checks a ROS descriptor cannot express: choices, an open lower bound, NaN / Inf; for a
        list, each of them for every element.
        """
        for v in (value,) if isinstance(value, (str, int, float)) else value:
            if self.choices and v not in self.choices:
                return f"parameter {self.name} must be one of {list(self.choices)}, got {value!r}"
            if self.element is float and not math.isfinite(v):
                return f"parameter {self.name} must be finite, got {value!r}"
            if self.lo_open and v <= self.lo:
                return f"parameter {self.name} must be > {self.lo:g}, got {value!r}"
        return None

    def coerce(self, value: Any) -> Any:
        """``value`` as this parameter's type (an int for a float is fine; a list or tuple for a list,
        given as a tuple), range checked; ValueError if not."""
        if self.type in _ELEMENT:
            return self._coerce_list(value)
        if self.type is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, self.type) or (self.type is int and isinstance(value, bool)):
            raise ValueError(f"parameter {self.name} must be {self.kind}, got {value!r}")
        if self.type in (int, float) and not (isinstance(value, float) and math.isnan(value)):
            if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
                raise ValueError(f"parameter {self.name} must be in {self.range}, got {value!r}")
        reason = self.refuse(value)
        if reason:
            raise ValueError(reason)
        return value

    def _coerce_list(self, value: Any) -> str | tuple:
        if self.type == StringOrList and isinstance(value, str):
            out: str | tuple = value  # one string: kept as it is
        elif isinstance(value, (list, tuple, array.array)):  # rclpy gives a DOUBLE_ARRAY as array.array
            items = []
            for v in value:
                if self.element is float and isinstance(v, int) and not isinstance(v, bool):
                    v = float(v)
                if not isinstance(v, self.element) or isinstance(v, bool):
                    raise ValueError(f"parameter {self.name} must be {self.kind}, got {value!r}")
                if (
                    self.element is float
                    and not math.isnan(v)
                    and ((self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi))
                ):
                    raise ValueError(f"parameter {self.name} must be {self.kind} in {self.range}, got {value!r}")
                items.append(v)
            out = tuple(items)
        else:
            raise ValueError(f"parameter {self.name} must be {self.kind}, got {value!r}")
        reason = self.refuse(out)
        if reason:
            raise ValueError(reason)
        return out


def string_list(value: str | tuple[str, ...]) -> list[str]:
    """The non-empty strings of a ``StringOrList`` value (one string, or a list of them)."""
    return [v for v in ((value,) if isinstance(value, str) else value) if v]


def specs(cls: type, prefix: str = "") -> list[ParamSpec]:
    """The parameters of a params dataclass, in field order; groups flattened to dotted names."""
    hints = typing.get_type_hints(cls)
    out: list[ParamSpec] = []
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            out += specs(kind, f"{prefix}{f.name}.")
            continue
        if kind not in TYPES or "param" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name}: a parameter needs param(...) and one of {TYPES}")
        out.append(ParamSpec(f"{prefix}{f.name}", kind, f.default, **f.metadata["param"]))
    return out


def build(cls: type[T], values: dict[str, Any], prefix: str = "") -> T:
    """An instance of ``cls`` from ``{dotted name: value}`` (missing names keep their defaults)."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(hints[f.name]):
            kwargs[f.name] = build(hints[f.name], values, f"{name}.")
        elif name in values:
            kwargs[f.name] = values[name]
    return cls(**kwargs)


def flat(params: object, prefix: str = "") -> dict[str, Any]:
    """``{dotted name: value}`` of a params dataclass instance (the inverse of :func:`build`)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flat(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def _flatten(mapping: dict, prefix: str = "") -> dict[str, Any]:
    """A ROS params mapping with nested groups (``unitree: {dds_domain: 0}``) as dotted names."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load_params(cls: type[T], node: str, path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> T:
    """``cls`` filled from the ``node: ros__parameters:`` section of a ROS params file.

    ``path`` defaults to ``config/<node>.yaml``; ``overrides`` (``{dotted name: value}``, like
    ``-p name:=value``) win over the file. Raises ValueError naming the file for an unknown
    parameter, a wrong type or a value out of range.
    """
    section, source = ros_parameters(node, path, ValueError)
    values = {**_flatten(section), **(overrides or {})}
    known = {s.name: s for s in specs(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"{source}: unknown parameter(s) of {node}: {unknown}")
    try:
        return build(cls, {name: known[name].coerce(v) for name, v in values.items()})
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
