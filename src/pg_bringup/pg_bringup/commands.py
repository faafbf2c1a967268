"""The subcommands of ``./pg`` and their one-line help: the single list that both the launcher (which
runs before any dependency is installed, so this module uses the standard library only) and the CLI read.
"""

COMMANDS: dict[str, str] = {
    "setup": "create .venv, install the pinned dependencies, build the workspace, compile the kernels (idempotent)",
    "test": "run the linters and the whole test suite (what CI runs)",
    "lint": "ruff check + ruff format --check",
    "demo": "design a gripper for the bundled object end to end, including the simulated pick",
    "design": "design a gripper and its insert trajectory for a mesh (see ./pg design --help)",
    "serve": "run the whole node graph in the foreground until SIGINT/SIGTERM, for clients that call it",
    "worker": "run trajectory/topology workers that any orchestrator on the ROS domain uses (this or another host)",
    "candidates": "rank grasp-configuration candidates for a mesh via the pg_grasp service",
    "replay": "summarize a recorded run (FILE.mcap), republish it to the graph, or recover an unfinished one",
    "simulate": "rerun the physics check (pickup trials, roll and tilt in MuJoCo) on a design record",
    "bench": "run the pipeline on the evaluation set (bench/objects) and write the results table",
    "exec": "run a command inside the workspace environment, e.g. ./pg exec -- python",
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: ./pg COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, text in COMMANDS.items()]
    lines += [
        "",
        "Every command first bootstraps what is missing (.venv, dependencies, colcon build).",
        "ROS discovery stays on this host unless a command is given --network subnet or --peer HOST;",
        "set ROS_DOMAIN_ID to choose the domain (default 0).",
        "./pg COMMAND --help shows the options of a command.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    if len(sys.argv) > 2 and sys.argv[1] == "check":
        if sys.argv[2] not in COMMANDS:
            print(f"pg: unknown command '{sys.argv[2]}'\n\n{usage()}", file=sys.stderr)
            sys.exit(2)
        sys.exit(0)
    print(usage())
