"""Trying the successful trajectories in turn until the topology stage makes a design of one."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TypeVar

from pg_core.errors import ErrorCode, PgError

T = TypeVar("T")
R = TypeVar("R")


def first_that_works(
    items: Iterable[T],
    attempt: Callable[[T], R],
    label: Callable[[T], str] = str,
    retry: tuple[int, ...] = (ErrorCode.TOPOLOGY_FAILED,),
    on_failure: Callable[[T, PgError], None] | None = None,
) -> tuple[T, R]:
    """(item, attempt(item)) for the first item, in order, whose attempt returns.

    An attempt that raises a PgError whose code is in ``retry`` moves on to the next item (``on_failure`` is
    told); any other exception ends the search at once. When every item fails, PgError with the last code and
    each failure's message after its ``label``; BAD_PARAMETER when there is no item at all.
    """
    failures: list[tuple[str, PgError]] = []
    for item in items:
        try:
            return item, attempt(item)
        except PgError as exc:
            if exc.code not in retry:
                raise
            failures.append((label(item), exc))
            if on_failure is not None:
                on_failure(item, exc)
    if not failures:
        raise PgError(ErrorCode.BAD_PARAMETER, "nothing to try")
    if len(failures) == 1:
        raise failures[0][1]
    text = "; ".join(f"{name}: {exc.message}" for name, exc in failures)
    raise PgError(failures[-1][1].code, f"all {len(failures)} failed ({text})")
