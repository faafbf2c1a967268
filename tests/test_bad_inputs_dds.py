"""The bad-input corpus (tests/bad_inputs.py) over DDS: one pg_grasp node, supervised, reading mesh files
only under the corpus folder, answers every request a message can carry with the case's code and message,
gets candidates for the inputs it rightly repairs, still serves a good request after every ten bad ones,
and never restarts."""

from __future__ import annotations

import json
import time

import pytest
import rosproc
from bad_inputs import GOOD, Case, cases, request_for, unreadable_skip_reason, write_corpus

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor
from pg_core.errors import ErrorCode
from pg_msgs.srv import GenerateGraspCandidates

pytestmark = pytest.mark.ros

WIRE = [case for case in cases() if case.wire]
GOOD_CASE = Case("good block", "file", ErrorCode.OK, file=GOOD)
LABEL = "pg_grasp"
GOOD_EVERY = 10  # bad requests between two good ones
ANSWER_TIMEOUT = 60.0  # s; the slowest case (a repaired mesh, then its candidates) takes ~2 s


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    """(call, allowed folder, supervisor): one node for the whole module, with mesh_roots = the corpus."""
    rosproc.isolate_domain()
    folder = tmp_path_factory.mktemp("bad_inputs")
    allowed = write_corpus(folder / "corpus")
    spec = NodeSpec(LABEL, "pg_grasp", "grasp_node")
    roots = {LABEL: ["-p", f"mesh_roots:={json.dumps([str(allowed)])}"]}
    with (
        Supervisor([spec], default_params_file(), folder / "logs", echo=None, extra_args=roots) as sup,
        rosproc.client_node("bad_inputs_test") as node,
    ):
        client = node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
        assert client.wait_for_service(timeout_sec=60), "the grasp service did not appear"

        def call(case: Case):
            future = client.call_async(request_for(case, allowed))
            return rosproc.wait_future(future, ANSWER_TIMEOUT, f"the answer to '{case.name}'")

        yield call, allowed, sup
        assert sup.running()[LABEL] and sup.restarts(LABEL) == 0, "the grasp node died or was restarted"


def assert_candidates(response, what: str) -> None:
    assert response.error.code == ErrorCode.OK, (
        f"{what}: {ErrorCode(response.error.code).name}: {response.error.message}"
    )
    assert len(response.candidates) > 0 and response.stable >= len(response.candidates), what


@pytest.mark.parametrize("index", range(len(WIRE)), ids=[case.name for case in WIRE])
def test_case_over_dds(grasp, index):
    call, allowed, _ = grasp
    case = WIRE[index]
    if case.file == "unreadable.stl" and (reason := unreadable_skip_reason(allowed / case.file)):
        pytest.skip(reason)
    started = time.monotonic()
    response = call(case)
    got = ErrorCode(response.error.code)
    assert got == case.expected, f"{case.name}: got {got.name}: {response.error.message}"
    assert case.needle in response.error.message, f"{case.name}: {response.error.message!r} lacks {case.needle!r}"
    if case.expected == ErrorCode.OK:
        assert_candidates(response, case.name)
    else:
        assert not response.candidates
    if case.max_seconds is not None:
        assert response.seconds < case.max_seconds, f"{case.name}: the node took {response.seconds:.3f} s"
        assert time.monotonic() - started < case.max_seconds + 2.0
    if index % GOOD_EVERY == GOOD_EVERY - 1:
        assert_candidates(call(GOOD_CASE), f"the good request after '{case.name}'")


def test_the_node_still_serves_after_the_whole_batch_and_never_restarted(grasp):
    call, _, sup = grasp
    assert_candidates(call(GOOD_CASE), "the good request after the batch")
    assert sup.running()[LABEL] and sup.restarts(LABEL) == 0
