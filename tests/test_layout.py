"""The layout holds: every package's modules import only packages below it (bringup → stages → pg_ros →
pg_core, pg_msgs anywhere; of the stages only pg_sim uses pg_pick), and README's layout lists every package."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LEVEL = {
    "pg_core": 0,
    "pg_msgs": 0,
    "pg_ros": 1,
    "pg_grasp": 2,
    "pg_traj": 2,
    "pg_topopt": 2,
    "pg_pick": 2,
    "pg_sim": 2,
    "pg_bringup": 3,
}
SIDEWAYS = {("pg_sim", "pg_pick")}  # the physics twin drives the UR driver's interface model


def imported_names(path: Path) -> set[str]:
    """The top-level names of every absolute import in the module (at any depth of its code)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def imported_packages(path: Path) -> set[str]:
    return imported_names(path) & set(LEVEL)


def allowed(importer: str, imported: str) -> bool:
    if imported == importer or LEVEL[imported] < LEVEL[importer]:
        return True
    return (importer, imported) in SIDEWAYS


def test_every_module_imports_downward_only():
    wrong = []
    for package in LEVEL:
        for module in sorted((ROOT / "src" / package / package).rglob("*.py")):
            wrong += [
                f"{module.relative_to(ROOT)} imports {name}"
                for name in sorted(imported_packages(module))
                if not allowed(package, name)
            ]
    assert not wrong, "\n".join(wrong)


def test_the_check_finds_an_upward_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("import numpy\nfrom pg_bringup.cli import main\nfrom pg_core import params\n")
    assert imported_packages(module) == {"pg_bringup", "pg_core"}
    assert not allowed("pg_traj", "pg_bringup") and not allowed("pg_traj", "pg_sim") and allowed("pg_sim", "pg_pick")


def test_readme_layout_lists_every_package():
    readme = (ROOT / "README.md").read_text()
    layout = readme[readme.index("## Layout") :]
    packages = sorted(path.parent.name for path in (ROOT / "src").glob("*/package.xml"))
    assert sorted(LEVEL) == packages
    assert all(f"src/{package}/" in layout for package in packages)


ROS_FREE = ("pg_core", "pg_grasp", "pg_traj", "pg_topopt", "pg_pick", "pg_sim")


def test_the_libraries_never_import_rclpy_only_their_nodes_do():
    """Algorithms are plain modules that tests and benchmarks import without a ROS graph: in the core and the
    stage packages only the node adapters (``node.py``, ``*_node.py``) import rclpy or pg_ros."""
    wrong = []
    for package in ROS_FREE:
        for module in sorted((ROOT / "src" / package / package).rglob("*.py")):
            if module.name == "node.py" or module.name.endswith("_node.py"):
                continue
            ros = {"rclpy", "pg_ros"} & imported_names(module)
            wrong += [f"{module.relative_to(ROOT)} imports {name}" for name in sorted(ros)]
    assert not wrong, "\n".join(wrong)
