"""Declare the pipeline's parameters on a node and read them back as a :class:`pg_core.params.Params`.

Every node declares every section it uses with the defaults of ``pg_core.params``; the shared params YAML
(``--ros-args --params-file``) overrides them. A value of the wrong type or out of range stops the node at
start-up with a message naming the parameter.
"""

from __future__ import annotations

from collections.abc import Iterable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node

from pg_core.params import SECTIONS, ParamError, Params, params_from_dict
from pg_core.paths import ANYWHERE


def declare_params(node: Node, sections: Iterable[str] = SECTIONS) -> Params:
    """Declare ``section.name`` for every parameter of ``sections``; return the resulting Params."""
    defaults = Params().flat()
    wanted = [k for k in defaults if k.split(".", 1)[0] in set(sections)]
    for name in wanted:
        if not node.has_parameter(name):
            node.declare_parameter(name, defaults[name])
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
