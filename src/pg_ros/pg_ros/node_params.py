"""Declare the pipeline's parameters on a node and read them back as a :class:`pg_core.params.Params`.

Every node declares every section it uses with the defaults of ``pg_core.params``, each with a descriptor
(meaning, unit, range, read-only); the shared params YAML (``--ros-args --params-file``) overrides them. A
value of the wrong type or out of range stops the node at start-up with a message naming the parameter; a
change at run time is refused (read-only): a request carries its own overrides instead.
"""

from __future__ import annotations

from collections.abc import Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node

from pg_core.params import SECTIONS, ParamError, Params, params_from_dict, spec
from pg_core.paths import ANYWHERE


def descriptor(name: str, default: object) -> ParameterDescriptor:
    """What a ROS client sees of ``section.name``: its meaning and unit, its range, and read-only (the nodes
    read their parameters once at start-up: a change at run time would be accepted and ignored)."""
    section, field = name.split(".", 1)
    meta = spec(section, field)
    lower, upper = meta["range"]
    out = ParameterDescriptor(description=f"{meta['doc']} [{meta['unit']}]", read_only=True)
    if lower is not None and upper is not None and not isinstance(default, bool):
        if isinstance(default, int):
            out.integer_range = [IntegerRange(from_value=int(lower), to_value=int(upper), step=1)]
        elif isinstance(default, float):
            out.floating_point_range = [FloatingPointRange(from_value=float(lower), to_value=float(upper), step=0.0)]
    return out


def declare_params(node: Node, sections: Iterable[str] = SECTIONS) -> Params:
    """Declare ``section.name`` for every parameter of ``sections`` (with :func:`descriptor`); return the
    resulting Params."""
    defaults = Params().flat()
    wanted = [k for k in defaults if k.split(".", 1)[0] in set(sections)]
    for name in wanted:
        if not node.has_parameter(name):
            node.declare_parameter(name, defaults[name], descriptor(name, defaults[name]))
    values = {name: node.get_parameter(name).value for name in wanted}
    try:
        return params_from_dict(values)
    except ParamError as exc:
        raise ParamError(f"node '{node.get_name()}': {exc}") from exc


def declare_roots(node: Node, name: str, default: list[str], meaning: str) -> tuple[str, ...]:
    """Declare the string-array parameter ``name`` (folders; see :mod:`pg_core.paths`) and return its value."""
    descriptor = ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY, description=meaning)
    value = node.declare_parameter(name, default, descriptor).value
    return tuple(str(root) for root in value if str(root))


def declare_mesh_roots(node: Node) -> tuple[str, ...]:
    """The folders a request's ``mesh_path`` may name (default: anywhere; ``./pg serve`` narrows it)."""
    return declare_roots(node, "mesh_roots", [ANYWHERE], "folders the mesh files of requests must lie in")
