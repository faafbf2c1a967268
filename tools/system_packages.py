#!/usr/bin/env python3
"""System packages the test suite needs beyond the virtual environment: Chromium for the report test.

``./pg setup`` and ``./pg test`` call this before anything uses them, so that ``git clone … && ./pg test``
passes on a fresh Debian machine. As root it installs what is missing from Debian's packages; otherwise it
says which command would (the test that needs a package then fails with the same hint). Standard library
only, like :mod:`bootstrap`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

# (what needs it, the executables that satisfy it, the Debian package that provides them)
PACKAGES = (("the report test (report.html in headless Chromium)", ("chromium", "chromium-browser"), "chromium"),)


def say(msg: str) -> None:
    print(f"[pg] {msg}", file=sys.stderr, flush=True)


def missing_packages() -> list[tuple[str, str]]:
    """(Debian package, what needs it) for each requirement none of whose executables is on PATH."""
    return [(package, need) for need, executables, package in PACKAGES if not any(map(shutil.which, executables))]


def install(packages: list[str]) -> bool:
    """Install ``packages`` with apt-get (as root); True when it worked."""
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", *packages]):
        if subprocess.call(cmd, env=env, stdout=subprocess.DEVNULL) != 0:
            say(f"'{' '.join(cmd)}' failed")
            return False
    return True


def ensure() -> int:
    """Install what is missing when that is possible; 0 when everything is there afterwards, else 1."""
    missing = missing_packages()
    if not missing:
        return 0
    names = [package for package, _ in missing]
    for package, need in missing:
        say(f"{need} needs Debian's '{package}' package, which is not installed")
    command = f"apt-get update && apt-get install -y {' '.join(names)}"
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        say(f"not root (or no apt-get): install it yourself with: sudo {command}")
        return 1
    say(f"installing {', '.join(names)} (this takes a minute or two, once)")
    if not install(names) or missing_packages():
        say(f"the install did not work; try by hand: {command}")
        return 1
    say(f"installed {', '.join(names)}")
    return 0


if __name__ == "__main__":
    sys.exit(ensure())
