"""The ./pg launcher and the bootstrap's change detection."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import bootstrap  # noqa: E402
import system_packages  # noqa: E402


def pg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=300)


def test_help_lists_every_command():
    from pg_bringup.commands import COMMANDS

    out = pg("--help")
    assert out.returncode == 0
    for name in COMMANDS:
        assert name in out.stdout


def test_unknown_command_is_a_clear_error():
    out = pg("frobnicate")
    assert out.returncode == 2
    assert "unknown command 'frobnicate'" in out.stderr
    assert "Traceback" not in out.stderr


def test_every_command_has_a_handler():
    for name in ("design", "demo", "candidates", "replay", "worker"):
        out = pg(name, "--help")
        assert out.returncode == 0, (name, out.stderr)
        assert "usage: ./pg" in out.stdout


def test_design_without_a_mesh_is_a_usage_error():
    out = pg("design")
    assert out.returncode == 2
    assert "the following arguments are required: mesh" in out.stderr


def test_setup_rebuilds_nothing_and_compiles_the_kernels_once():
    """Nothing changed since the suite started: no rebuild. The first setup of these sources compiles the
    kernels (unless one did already); the next one finds them compiled and is quick."""
    first = pg("setup")
    assert first.returncode == 0, first.stderr
    assert "colcon build" not in first.stderr
    assert "warning" not in first.stderr, first.stderr
    second = pg("setup")
    assert second.returncode == 0, second.stderr
    assert "colcon build" not in second.stderr and "compiling" not in second.stderr, second.stderr


def test_msg_change_changes_the_build_key(tmp_path, monkeypatch):
    src = tmp_path / "src" / "pkg" / "msg"
    src.mkdir(parents=True)
    (src / "A.msg").write_text("float64 x\n")
    (tmp_path / "src" / "pkg" / "node.py").write_text("print(1)\n")
    ws = tmp_path / "ros2_ws"
    ws.mkdir()
    monkeypatch.setattr(bootstrap, "ROOT", tmp_path)
    monkeypatch.setattr(bootstrap, "SRC", tmp_path / "src")
    monkeypatch.setattr(bootstrap, "WS", ws)
    files = [p for p in bootstrap.build_inputs() if p.is_file()]
    key = bootstrap.digest(files)
    (tmp_path / "src" / "pkg" / "node.py").write_text("print(2)\n")  # Python is symlinked: no rebuild
    assert bootstrap.digest([p for p in bootstrap.build_inputs() if p.is_file()]) == key
    (src / "A.msg").write_text("float64 x\nfloat64 y\n")
    assert bootstrap.digest([p for p in bootstrap.build_inputs() if p.is_file()]) != key


def test_cmake_fix_is_idempotent(tmp_path, monkeypatch):
    venv = tmp_path / "venv"
    f = venv / "share" / "pkg" / "cmake" / "x.cmake"
    f.parent.mkdir(parents=True)
    host = f"{bootstrap.BUILD_HOST_PYTHON_INCLUDE};{bootstrap.BUILD_HOST_NUMPY_INCLUDE}"
    f.write_text(f'INTERFACE_INCLUDE_DIRECTORIES "{host}"')
    monkeypatch.setattr(bootstrap, "VENV", venv)
    monkeypatch.setattr(bootstrap, "STAMPS", venv / ".stamps")
    monkeypatch.setattr(bootstrap, "python_paths", lambda: ("/here/include", "/here/numpy"))
    assert bootstrap.fix_cmake_paths() == 1
    assert f.read_text() == 'INTERFACE_INCLUDE_DIRECTORIES "/here/include;/here/numpy"'
    (venv / ".stamps" / "cmake-fix").unlink()
    assert bootstrap.fix_cmake_paths() == 0  # nothing left to rewrite
    assert f.read_text() == 'INTERFACE_INCLUDE_DIRECTORIES "/here/include;/here/numpy"'


def test_system_packages_says_how_to_install_what_is_missing_when_not_root(monkeypatch, capsys):
    packages = system_packages
    monkeypatch.setattr(packages.shutil, "which", lambda name: None)
    monkeypatch.setattr(packages.os, "geteuid", lambda: 1000)
    monkeypatch.setattr(packages, "install", lambda names: pytest.fail("must not install when not root"))
    assert packages.missing_packages() == [("chromium", packages.PACKAGES[0][0])]
    assert packages.ensure() == 1
    assert "sudo apt-get update && apt-get install -y chromium" in capsys.readouterr().err


def test_system_packages_does_nothing_when_everything_is_there(monkeypatch):
    packages = system_packages
    monkeypatch.setattr(packages.shutil, "which", lambda name: f"/usr/bin/{name}")
    monkeypatch.setattr(packages, "install", lambda names: pytest.fail("nothing to install"))
    assert packages.missing_packages() == [] and packages.ensure() == 0
