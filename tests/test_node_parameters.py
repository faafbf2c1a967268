"""What a ROS client sees of a node's parameters: meaning, unit and range from pg_core.params, and a change at
run time refused (the nodes read their parameters once; a request carries its own overrides)."""

from __future__ import annotations

import pytest
import rosproc
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor

pytestmark = pytest.mark.ros


def test_descriptors_say_unit_and_range_and_a_change_is_refused(tmp_path):
    rosproc.isolate_domain()
    spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")
    with Supervisor([spec], default_params_file(), tmp_path, echo=None), rosproc.client_node("params_test") as node:
        describe = node.create_client(DescribeParameters, "/pg_grasp/describe_parameters")
        assert describe.wait_for_service(timeout_sec=60)
        request = DescribeParameters.Request(names=["grasp.mu", "grasp.n_points", "scene.grasp_joints"])
        mu, points, joints = rosproc.wait_future(describe.call_async(request), 30, "descriptors").descriptors
        assert "friction" in mu.description and "[1]" in mu.description and mu.read_only
        assert (mu.floating_point_range[0].from_value, mu.floating_point_range[0].to_value) == (0.0, 5.0)
        assert (points.integer_range[0].from_value, points.integer_range[0].to_value) == (3, 100000)
        assert "[rad]" in joints.description and not joints.floating_point_range  # arrays carry no range

        change = node.create_client(SetParameters, "/pg_grasp/set_parameters")
        assert change.wait_for_service(timeout_sec=30)
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.9)
        answer = rosproc.wait_future(
            change.call_async(SetParameters.Request(parameters=[Parameter(name="grasp.mu", value=value)])), 30, "set"
        )
        assert not answer.results[0].successful and "read-only" in answer.results[0].reason
        get = node.create_client(GetParameters, "/pg_grasp/get_parameters")
        assert get.wait_for_service(timeout_sec=30)
        values = rosproc.wait_future(get.call_async(GetParameters.Request(names=["grasp.mu"])), 30, "get").values
        assert values[0].double_value == 0.5
