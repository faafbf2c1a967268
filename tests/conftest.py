"""Every test leaves its ROS domain empty: a node process it started and did not stop is a failure.

A process left running on a domain is more than untidy: a later test that draws the same domain from
``rosproc.isolate_domain`` sees its topics and actions (a recorder records its action status, a client
finds its servers), which turns one test's leak into another test's unexplained failure.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time

import pytest
import rosproc

GRACE_S = 10.0


@pytest.fixture(autouse=True)
def no_process_left_on_the_domain():
    before = os.environ.get("ROS_DOMAIN_ID")
    yield
    domain = os.environ.get("ROS_DOMAIN_ID")
    if domain is None or domain == before:
        return
    deadline = time.monotonic() + GRACE_S
    while (left := rosproc.processes_on_domain(domain)) and time.monotonic() < deadline:
        time.sleep(0.2)
    if not left:
        return
    described = [f"{pid} {rosproc.command_line(pid)[:160]}" for pid in left]
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    pytest.fail(f"processes still running on ROS domain {domain} after the test:\n" + "\n".join(described))
