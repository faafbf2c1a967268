"""The node list, and the launch file built from it (launch/launch_ros are not on PyPI: the test gives the
launch file stand-ins that record what it asks for, then compares with the supervisor's list)."""

import sys
import types
from pathlib import Path

from pg_bringup.graph import graph_nodes, host_label, traj_namespaces, worker_nodes

LAUNCH = Path(__file__).resolve().parents[1] / "launch" / "graph.launch.py"


def test_graph_contents():
    names = [n.label for n in graph_nodes(workers=3)]
    assert names[0] == "pg_grasp" and names[-1] == "orchestrator"
    assert [n for n in names if n.endswith("pg_traj")] == ["traj_0/pg_traj", "traj_1/pg_traj", "traj_2/pg_traj"]
    assert "sim_ur5" in names and "recorder" in names
    assert "sim_ur5" not in [n.label for n in graph_nodes(simulated=False)]
    assert traj_namespaces(2) == ["/traj_0", "/traj_1"]
    bare = [n.label for n in graph_nodes(workers=0, topopt=False)]  # relies on ./pg worker's servers
    assert not [n for n in bare if n.endswith(("pg_traj", "pg_topopt"))] and "orchestrator" in bare


def test_a_hosts_workers_have_names_of_their_own():
    assert host_label("cell-pc.local") == "cell_pc_local" and host_label("10.0.0.7") == "h10_0_0_7"
    nodes = worker_nodes("cell-pc", traj=2, topopt=1)
    assert [n.label for n in nodes] == [
        "traj_cell_pc_0/pg_traj",
        "traj_cell_pc_1/pg_traj",
        "topopt_cell_pc_0/pg_topopt",
    ]
    assert not {n.label for n in nodes} & {n.label for n in graph_nodes(workers=4)}


def test_ros_args_carry_params_and_namespace():
    spec = graph_nodes(workers=1)[1]
    args = spec.ros_args("/p.yaml")
    assert args[:3] == ["--ros-args", "--params-file", "/p.yaml"]
    assert "__ns:=/traj_0" in args and "__node:=pg_traj" in args


def _stand_ins(monkeypatch, made):
    launch = types.ModuleType("launch")
    launch.LaunchDescription = lambda items: items
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = lambda name, default_value, description="": ("arg", name, default_value)
    actions.OpaqueFunction = lambda function: ("fn", function)
    subs = types.ModuleType("launch.substitutions")

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    subs.LaunchConfiguration = LaunchConfiguration
    ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = lambda **kw: made.append(kw) or kw
    for name, mod in {
        "launch": launch,
        "launch.actions": actions,
        "launch.substitutions": subs,
        "launch_ros": ros,
        "launch_ros.actions": ros_actions,
    }.items():
        monkeypatch.setitem(sys.modules, name, mod)
    import ament_index_python.packages as idx

    monkeypatch.setattr(idx, "get_package_share_directory", lambda pkg: f"/share/{pkg}")


def test_launch_file_starts_the_supervisors_nodes(monkeypatch):
    made: list[dict] = []
    _stand_ins(monkeypatch, made)
    code = compile(LAUNCH.read_text(), str(LAUNCH), "exec")
    scope: dict = {}
    exec(code, scope)
    items = scope["generate_launch_description"]()
    args = {i[1]: i[2] for i in items if i[0] == "arg"}
    assert args["params_file"] == "/share/pg_bringup/config/params.yaml"
    fn = next(i[1] for i in items if i[0] == "fn")
    fn({"params_file": "/p.yaml", "workers": "2", "simulated": "true", "record": "false"})
    expected = graph_nodes(workers=2, simulated=True, record=False)
    assert [(m["package"], m["executable"], m["name"], m["namespace"] or "") for m in made] == [
        (s.package, s.executable, s.name, s.namespace) for s in expected
    ]
    assert all(m["parameters"] == ["/p.yaml"] for m in made)
