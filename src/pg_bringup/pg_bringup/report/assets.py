"""The report's package data: the page template, the stylesheet, the viewer's scripts and the vendored
three.js bundle (``vendor/``, written by ``tools/vendor_three.py``), read from the installed package."""

from __future__ import annotations

import functools
import json
from importlib import resources
from typing import Any

PACKAGE = "pg_bringup.report"
THREE_BUNDLE = "vendor/three.min.js"
THREE_MANIFEST = "vendor/three.json"


@functools.cache
def text(name: str) -> str:
    """The package data file ``name`` (a path inside the package) as text."""
    return resources.files(PACKAGE).joinpath(name).read_text(encoding="utf-8")


def three_manifest() -> dict[str, Any]:
    """What the vendored bundle is: the three package and its tarball's sha256, the bundler, the names
    the bundle exports on the ``THREE`` global and the bundle's own sha256."""
    return json.loads(text(THREE_MANIFEST))


def script(name: str) -> str:
    """``<script>`` element inlining the package's script ``name``. A source holding ``</script`` or
    ``<!--`` would end or confuse the element, so it is refused rather than escaped (escaping can change
    what a regular expression or template string in it means)."""
    source = text(name)
    for bad in ("</script", "<!--"):
        if bad in source.lower():
            raise ValueError(f"{name} holds {bad!r} and cannot be inlined in a <script> element")
    return f"<script>\n{source}\n</script>"
