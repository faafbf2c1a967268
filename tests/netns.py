"""Several "hosts" on one machine for tests: Linux network namespaces, each with its own address, joined by a
bridge in a namespace of their own (the cell's switch). Made by the test and removed after it, processes
included; all traffic stays inside them. Needs root (CAP_NET_ADMIN) and ``ip``; :func:`unavailable` says why
not when they cannot be made here.

Each process runs in its host's namespace with a UTS namespace of its own whose host name is the host's,
so what a program reads as its host name is the host it stands for.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

SUBNET = "10.231.0"  # /24 inside the namespaces only: nothing outside them sees it


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def unavailable() -> str:
    """Why network namespaces cannot be made here ("" when they can)."""
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2)"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    probe = f"pgprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"'ip netns add' failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return ""


class Hosts:
    """``with Hosts(["cell", "hostb"]) as hosts: hosts.start("hostb", [...], log)`` — one namespace per name."""

    def __init__(self, names: list[str]) -> None:
        tag = str(os.getpid() % 100000)
        self.names = list(names)
        self.switch = f"pg{tag}sw"
        self.namespaces = {name: f"pg{tag}h{index}" for index, name in enumerate(self.names)}
        self.links = {name: f"pg{tag}h{index}" for index, name in enumerate(self.names)}  # the host's end
        self.addresses = {name: f"{SUBNET}.{index + 1}" for index, name in enumerate(self.names)}
        self._procs: list[subprocess.Popen] = []

    def __enter__(self) -> Hosts:
        try:
            self._make()
        except BaseException:
            self.remove()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.remove()

    def _make(self) -> None:
        _ip("netns", "add", self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for name in self.names:
            namespace, link, port = self.namespaces[name], self.links[name], f"{self.links[name]}p"
            _ip("netns", "add", namespace)
            _ip("-n", namespace, "link", "set", "lo", "up")
            _ip("link", "add", link, "type", "veth", "peer", "name", port)
            _ip("link", "set", link, "netns", namespace)
            _ip("link", "set", port, "netns", self.switch)
            _ip("-n", self.switch, "link", "set", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", namespace, "addr", "add", f"{self.addresses[name]}/24", "dev", link)
            _ip("-n", namespace, "link", "set", link, "up")
            _ip("-n", namespace, "route", "add", "224.0.0.0/4", "dev", link)  # DDS discovery is multicast

    def start(self, host: str, command: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen:
        """Run ``command`` on ``host`` (its namespace, its host name); stdout and stderr go to ``log``."""
        wrapped = ["ip", "netns", "exec", self.namespaces[host], "unshare", "--uts", "sh", "-c"]
        wrapped += [f'hostname {host} && exec "$@"', "sh", *command]
        with open(log, "w") as out:
            proc = subprocess.Popen(wrapped, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        self._procs.append(proc)
        return proc

    def unplug(self, host: str) -> None:
        """Take ``host`` off the network (its link down): its processes run on, unreachable."""
        _ip("-n", self.namespaces[host], "link", "set", self.links[host], "down")

    def remove(self) -> None:
        """Stop every process started here or left in the namespaces, then delete the namespaces."""
        for proc in self._procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + 15.0
        for proc in self._procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for namespace in [*self.namespaces.values(), self.switch]:
            pids = subprocess.run(["ip", "netns", "pids", namespace], capture_output=True, text=True).stdout.split()
            for pid in pids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True)
