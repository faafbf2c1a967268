"""The successful trajectories tried in turn by the topology stage."""

import pytest

from pg_bringup.fallback import first_that_works
from pg_core.errors import ErrorCode, PgError


def _attempt(fail: set[int], code=ErrorCode.TOPOLOGY_FAILED):
    tried = []

    def attempt(item: int) -> str:
        tried.append(item)
        if item in fail:
            raise PgError(code, f"item {item} failed")
        return f"design {item}"

    return attempt, tried


def test_the_first_that_works_is_kept_and_the_rest_are_not_tried():
    attempt, tried = _attempt({0})
    told = []
    assert first_that_works([0, 1, 2], attempt, on_failure=lambda i, e: told.append((i, e.code))) == (1, "design 1")
    assert tried == [0, 1] and told == [(0, ErrorCode.TOPOLOGY_FAILED)]


def test_when_every_item_fails_the_error_names_each():
    attempt, tried = _attempt({0, 1})
    with pytest.raises(PgError) as err:
        first_that_works([0, 1], attempt, label=lambda i: f"rank {i}")
    assert tried == [0, 1] and err.value.code == ErrorCode.TOPOLOGY_FAILED
    assert err.value.message == "all 2 failed (rank 0: item 0 failed; rank 1: item 1 failed)"
    attempt, _ = _attempt({0})
    with pytest.raises(PgError) as err:
        first_that_works([0], attempt)
    assert err.value.message == "item 0 failed"


def test_other_errors_end_the_search_at_once():
    attempt, tried = _attempt({0}, ErrorCode.INTERNAL)
    with pytest.raises(PgError) as err:
        first_that_works([0, 1], attempt)
    assert err.value.code == ErrorCode.INTERNAL and tried == [0]
    with pytest.raises(PgError) as err:
        first_that_works([], attempt)
    assert err.value.code == ErrorCode.BAD_PARAMETER
