"""``./pg`` subcommands (run by the launcher inside the sourced workspace environment)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from pg_bringup.commands import COMMANDS, usage

ROOT = Path(os.environ.get("PG_ROOT", Path.cwd()))


def cmd_lint(args: list[str]) -> int:
    """ruff check + format check over the repository."""
    rc = subprocess.call([sys.executable, "-m", "ruff", "check", *args, str(ROOT)])
    return rc or subprocess.call([sys.executable, "-m", "ruff", "format", "--check", str(ROOT)])


def cmd_test(args: list[str]) -> int:
    """Lint, then the whole pytest suite; pytest's 'no tests collected' (exit 5) counts as a failure."""
    print("== lint", flush=True)
    rc = cmd_lint([])
    if rc:
        print("pg test: lint failed (run ./pg lint, or ruff format . to fix formatting)", file=sys.stderr)
        return rc
    # What the suite needs outside the venv (Chromium); a test that needs a missing one fails with the hint.
    subprocess.call([sys.executable, str(ROOT / "tools" / "system_packages.py")], cwd=ROOT)
    print("== pytest", flush=True)
    rc = subprocess.call([sys.executable, "-m", "pytest", *args], cwd=ROOT)
    if rc == 5:
        print("pg test: pytest collected no tests: that is a failure", file=sys.stderr)
        return 1
    return rc


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"pg: unknown command '{name}'\n\n{usage()}", file=sys.stderr)
        return 2
    if name == "lint":
        return cmd_lint(rest)
    if name == "test":
        return cmd_test(rest)
    if name == "design":
        from pg_bringup.design_cli import main as design_main

        return design_main(rest)
    if name == "demo":
        from pg_bringup.design_cli import demo_main

        return demo_main(rest)
    if name == "serve":
        from pg_bringup.serve_cli import main as serve_main

        return serve_main(rest)
    if name == "worker":
        from pg_bringup.worker_cli import main as worker_main

        return worker_main(rest)
    if name == "candidates":
        from pg_bringup.candidates_cli import main as candidates_main

        return candidates_main(rest)
    if name == "bench":
        from pg_bringup.bench_cli import main as bench_main

        return bench_main(rest)
    if name == "replay":
        from pg_bringup.replay_cli import main as replay_main

        return replay_main(rest)
    if name == "simulate":
        from pg_bringup.simulate_cli import main as simulate_main

        return simulate_main(rest)
    if name == "exec":  # the launcher runs it itself; reached only when called as a module
        print("pg exec: run it as ./pg exec -- CMD", file=sys.stderr)
        return 2
    raise AssertionError(f"command '{name}' is listed in COMMANDS but has no handler")


if __name__ == "__main__":
    sys.exit(main())
