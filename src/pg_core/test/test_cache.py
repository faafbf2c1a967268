"""The numba cache folder follows the sources of the kernels, not only their own file's time stamp."""

import sys

import numba

from pg_core import cache


def _package(root, name, files):
    pkg = root / name
    pkg.mkdir(exist_ok=True)
    for file, text in files.items():
        (pkg / file).write_text(text)


def test_the_key_changes_with_any_numba_source_and_only_with_those(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    node = "Y = 1  # calls numba code\n"
    _package(tmp_path, "pk_a", {"__init__.py": "", "kern.py": "import numba\nX = 1\n", "node.py": node})
    _package(tmp_path, "pk_b", {"__init__.py": "", "callee.py": "import numba\nZ = 1\n"})
    key = cache.sources_key(("pk_a", "pk_b"))
    assert key == cache.sources_key(("pk_a", "pk_b", "no_such_package"))
    (tmp_path / "pk_a" / "node.py").write_text("Y = 2  # calls numba code\n")  # imports no numba: same kernels
    assert cache.sources_key(("pk_a", "pk_b")) == key
    (tmp_path / "pk_b" / "callee.py").write_text("import numba\nZ = 2\n")  # a callee in another package
    changed = cache.sources_key(("pk_a", "pk_b"))
    assert changed != key
    (tmp_path / "pk_b" / "callee.py").write_text("import numba\nZ = 1\n")
    assert cache.sources_key(("pk_a", "pk_b")) == key
    sys.modules.pop("pk_a", None)


def test_numba_is_pointed_at_the_keyed_folder():
    # pg_traj's import configured it (this suite imports it): under the project cache, named by the key.
    import pg_traj  # noqa: F401

    folder = cache.configure_numba()
    assert str(folder) == numba.config.CACHE_DIR
    assert folder.name == cache.sources_key()
    assert cache.configure_numba() == folder
