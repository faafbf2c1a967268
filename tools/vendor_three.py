#!/usr/bin/env python3
"""Vendor three.js into the report package: one minified script that the report inlines.

three 0.187.0 ships ES modules only, unminified (``build/three.module.js`` imports
``build/three.core.js``: 2.1 MB together), and ``OrbitControls`` imports ``'three'``. A page that must
open offline from one file cannot fetch modules, so this script bundles what the report's viewer uses
(:data:`EXPORTS`) with esbuild into one minified IIFE that defines the global ``THREE``; unused parts of
three are tree-shaken away. The page inlines that bundle as a classic ``<script>``: no import map, no
module loading.

Steps: ``npm pack three@VERSION`` and check the tarball's sha256 against :data:`THREE_SHA256`; install it
and esbuild@ESBUILD_VERSION into a temporary folder (``--ignore-scripts``); bundle; write
``vendor/three.min.js``, three's MIT licence ``vendor/three.LICENSE`` and ``vendor/three.json`` (what was
bundled, from what, and the bundle's sha256) into ``src/pg_bringup/pg_bringup/report/``.

Needs node and npm with the registry reachable; standard library only. Run it after changing a version
or a name the viewer uses (``python3 tools/vendor_three.py``) and commit the three files it writes.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

THREE_VERSION = "0.187.0"
THREE_SHA256 = "ff540832ded0cfe919764d24a3d88f3e2a05f23303f876423e4f893841e90728"  # three-0.187.0.tgz
ESBUILD_VERSION = "0.28.2"
EXPORTS = (  # what viewer.js takes from THREE (a test checks that the viewer uses no other name)
    "AxesHelper",
    "BufferAttribute",
    "BufferGeometry",
    "Color",
    "DirectionalLight",
    "DoubleSide",
    "Float32BufferAttribute",
    "GridHelper",
    "Group",
    "HemisphereLight",
    "Line",
    "LineBasicMaterial",
    "Matrix4",
    "Mesh",
    "MeshPhongMaterial",
    "PerspectiveCamera",
    "Scene",
    "SphereGeometry",
    "Vector3",
    "WebGLRenderer",
)
ADDONS = {"OrbitControls": "three/addons/controls/OrbitControls.js"}
OUT = Path(__file__).resolve().parents[1] / "src" / "pg_bringup" / "pg_bringup" / "report" / "vendor"


def say(msg: str) -> None:
    print(f"[vendor_three] {msg}", file=sys.stderr, flush=True)


def run(cmd: list[str], cwd: Path) -> str:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"[vendor_three] {' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    return done.stdout


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fetch_three(work: Path) -> Path:
    """The verified three tarball in ``work``."""
    run(["npm", "pack", f"three@{THREE_VERSION}", "--pack-destination", str(work), "--silent"], work)
    tarball = work / f"three-{THREE_VERSION}.tgz"
    digest = sha256(tarball)
    if digest != THREE_SHA256:
        raise SystemExit(f"[vendor_three] {tarball.name} has sha256 {digest}, expected {THREE_SHA256}")
    say(f"{tarball.name}: sha256 checked")
    return tarball


def entry_source() -> str:
    """The bundle's entry module: the names the viewer uses, re-exported."""
    names = ", ".join(EXPORTS)
    lines = [f"export {{ {names} }} from 'three';"]
    lines += [f"export {{ {name} }} from '{path}';" for name, path in ADDONS.items()]
    return "\n".join(lines) + "\n"


def bundle(work: Path, tarball: Path) -> Path:
    """Install three (from the checked tarball) and esbuild in ``work`` and bundle; the bundle's path."""
    (work / "package.json").write_text('{"name": "vendor-three", "private": true}\n')
    run(["npm", "install", "--no-save", "--ignore-scripts", "--no-audit", "--no-fund", str(tarball),
         f"esbuild@{ESBUILD_VERSION}"], work)  # fmt: skip
    (work / "entry.js").write_text(entry_source())
    out = work / "three.min.js"
    banner = f"/* three.js {THREE_VERSION} (MIT, see three.LICENSE), bundled by tools/vendor_three.py */"
    run(
        [str(work / "node_modules" / ".bin" / "esbuild"), "entry.js", "--bundle", "--minify", "--format=iife",
         "--global-name=THREE", "--legal-comments=none", f"--banner:js={banner}", f"--outfile={out}"],
        work,
    )  # fmt: skip
    return out


def main() -> int:
    if shutil.which("npm") is None:
        raise SystemExit("[vendor_three] npm is not on PATH (install node and npm)")
    with tempfile.TemporaryDirectory(prefix="vendor-three-") as tmp:
        work = Path(tmp)
        tarball = fetch_three(work)
        built = bundle(work, tarball)
        source = built.read_text(encoding="utf-8")
        for bad in ("</script", "<!--"):  # the page inlines the bundle in a <script> element
            if bad in source.lower():
                raise SystemExit(f"[vendor_three] the bundle holds {bad!r}; it cannot be inlined")
        with tarfile.open(tarball) as tar:
            licence = tar.extractfile("package/LICENSE").read()
        OUT.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, OUT / "three.min.js")
        (OUT / "three.LICENSE").write_bytes(licence)
    manifest = {
        "package": f"three@{THREE_VERSION}",
        "tarball_sha256": THREE_SHA256,
        "bundler": f"esbuild@{ESBUILD_VERSION}",
        "global": "THREE",
        "exports": sorted([*EXPORTS, *ADDONS]),
        "bundle": "three.min.js",
        "bundle_sha256": sha256(OUT / "three.min.js"),
    }
    (OUT / "three.json").write_text(json.dumps(manifest, indent=2) + "\n")
    say(f"wrote {OUT / 'three.min.js'} ({(OUT / 'three.min.js').stat().st_size} bytes), three.LICENSE, three.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
