"""A node's parameters declared from its params dataclass (robogesture.params), changed at run time.

:class:`NodeParams` declares every field of the dataclass on the node with a full descriptor: the
field's type (static typing, never ``dynamic_typing``), its description, its range
(FloatingPointRange / IntegerRange), ``additional_constraints`` in words, and ``read_only`` unless
the field is ``runtime=True``. rclpy (Jazzy) then checks every set_parameters call itself, before
any callback, and refuses with a reason: a value of another type ("Wrong parameter type", e.g. a
string for a float), out of range ("out of range"), or a read-only parameter ("Trying to set a
read-only parameter"). On top of that this module

- takes an integer for a float parameter as that float, at start (``200`` for ``200.0`` in a
  params file or ``-p``) and at run time (``ros2 param set /node x 1``): static typing would
  refuse it; likewise a list of integers for a list of floats;
- declares a list parameter statically typed (STRING_ARRAY, DOUBLE_ARRAY; its range, which a ROS
  range cannot say for a list, is checked here) and a ``StringOrList`` one (a path, or a list of
  paths) with dynamic typing, its type then checked here;
- refuses what a descriptor cannot express, with the reason: a string not among its choices, a
  number at an open lower bound (``0 < vel_scale``), NaN or Inf;
- hands a valid change of run-time parameters to the node's ``apply(new, changed)``, which applies
  it (from its next tick or chunk) or returns why it cannot; only then does rclpy store the new
  values. The change is logged.

A bad value at start raises ValueError naming the parameter (``run_node`` turns it into exit code 2).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from robogesture.params import SCALARS, Floats, ParamSpec, Strings, build, flat, specs

T = TypeVar("T")
Apply = Callable[[T, frozenset[str]], str | None]  # (new values, changed names) -> why not, or None

ROS_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    Strings: ParameterType.PARAMETER_STRING_ARRAY,
    Floats: ParameterType.PARAMETER_DOUBLE_ARRAY,
}
# the others (StringOrList) are declared with dynamic typing: no one ROS type is all they may be
INT64 = (-(2**63), 2**63 - 1)


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter (static type, range, read-only, description)."""
    d = ParameterDescriptor(
        name=spec.name,
        description=spec.description,
        additional_constraints=spec.constraints(),
        read_only=spec.read_only,
    )
    if spec.type not in ROS_TYPES:
        d.dynamic_typing = True
        return d
    d.type = ROS_TYPES[spec.type]
    if (spec.lo is None and spec.hi is None) or spec.type not in SCALARS:  # a list's range: in the constraints
        return d
    if spec.type is float:
        lo = -float("inf") if spec.lo is None else float(spec.lo)
        hi = float("inf") if spec.hi is None else float(spec.hi)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif spec.type is int:
        lo = INT64[0] if spec.lo is None else int(spec.lo)
        hi = INT64[1] if spec.hi is None else int(spec.hi)
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    return d


class NodeParams(Generic[T]):
    """Declares the parameters of ``cls`` on ``node``; ``values`` is the filled dataclass.

    ``apply(new, changed)`` is called for a valid change of run-time parameters (``new``: the whole
    dataclass with the change, ``changed``: the names set); it returns None once applied, or the
    reason to refuse (a ValueError it raises counts as that reason). Required when ``cls`` has
    run-time parameters.
    """

    def __init__(self, node: Node, cls: type[T], apply: Apply | None = None) -> None:
        self._node, self._cls, self._apply = node, cls, apply
        self.specs = {s.name: s for s in specs(cls)}
        runtime = [s.name for s in self.specs.values() if s.runtime]
        if runtime and apply is None:
            raise TypeError(f"{cls.__name__} has run-time parameters {runtime}: NodeParams needs apply")
        self.values: T = build(cls, {name: self._declare(s) for name, s in self.specs.items()})
        self.changes = 0  # accepted run-time changes
        # after the declarations: rclpy also runs these callbacks for each declare_parameter
        node.add_pre_set_parameters_callback(self._ints_as_floats)
        node.add_on_set_parameters_callback(self._on_set)

    @property
    def runtime_names(self) -> list[str]:
        return [s.name for s in self.specs.values() if s.runtime]

    def _declare(self, spec: ParamSpec):
        default = spec.default
        if spec.type is float:
            default = float(default)
        elif spec.type not in SCALARS:  # a list: rclpy takes a list (of floats for DOUBLE_ARRAY)
            default = default if isinstance(default, str) else [spec.element(v) for v in default]
        # rclpy keeps the params-file / -p values in _parameter_overrides (it has no public accessor);
        # an integer there for a float parameter would fail the static type: give it as the float
        overrides = self._node._parameter_overrides
        given = overrides.get(spec.name)
        if given is not None:
            overrides[spec.name] = self._as_float(spec, given)
        try:
            value = self._node.declare_parameter(spec.name, default, descriptor(spec)).value
        except InvalidParameterTypeException:
            raise ValueError(f"parameter {spec.name} must be {spec.kind}, got {given.value!r}") from None
        except InvalidParameterValueException:  # out of the descriptor's range
            raise ValueError(f"parameter {spec.name} must be in {spec.range}, got {given.value!r}") from None
        if spec.type not in SCALARS:  # a list: element types (dynamic typing: the type too) and ranges
            return spec.coerce(value)
        reason = spec.refuse(value)
        if reason:
            raise ValueError(reason)
        return value

    @staticmethod
    def _as_float(spec: ParamSpec, prm: Parameter) -> Parameter:
        """An integer (list) given for a float (list) parameter as that float (list)."""
        if spec.type is float and prm.type_ is Parameter.Type.INTEGER:
            return Parameter(prm.name, value=float(prm.value))
        if spec.type == Floats and prm.type_ is Parameter.Type.INTEGER_ARRAY:
            return Parameter(prm.name, value=[float(v) for v in prm.value])
        return prm

    def _ints_as_floats(self, parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for prm in parameters:
            spec = self.specs.get(prm.name)
            out.append(prm if spec is None else self._as_float(spec, prm))
        return out

    def _refuse(self, reason: str) -> SetParametersResult:
        self._node.get_logger().warn(f"parameter change refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Type, range and read-only were checked by rclpy already; the rest, then the node's apply."""
        changes = {}
        for prm in parameters:
            spec = self.specs.get(prm.name)
            if spec is None:  # not one of the dataclass's (use_sim_time, ...)
                continue
            if spec.type not in SCALARS:  # a list, as a tuple; its elements' types and ranges
                try:
                    changes[prm.name] = spec.coerce(prm.value)
                except ValueError as exc:
                    return self._refuse(str(exc))
                continue
            reason = spec.refuse(prm.value)
            if reason:
                return self._refuse(reason)
            changes[prm.name] = prm.value
        if not changes:
            return SetParametersResult(successful=True)
        old = flat(self.values)
        try:
            new = build(self._cls, {**old, **changes})
            reason = self._apply(new, frozenset(changes))
        except ValueError as exc:
            reason = str(exc)
        except Exception as exc:  # noqa: BLE001 - a failed apply must refuse, not take the node down
            reason = f"applying {changes} failed: {exc!r}"
        if reason:
            return self._refuse(reason)
        self.values = new
        self.changes += 1
        said = ", ".join(f"{n} {old[n]!r} -> {v!r}" for n, v in changes.items())
        self._node.get_logger().info(f"parameters set: {said}")
        return SetParametersResult(successful=True)
