"""Tiny job functions for the sweep tests (importable by worker processes)."""

from __future__ import annotations

from pathlib import Path


def square(x: int, out: str) -> dict[str, int]:
    (Path(out) / "note.txt").write_text(f"{x}")
    return {"x": x, "square": x * x}


def flaky(x: int, out: str) -> dict[str, int]:
    """Fails on its first attempt, succeeds on the second (a marker file remembers)."""
    marker = Path(out) / "attempted"
    if not marker.exists():
        marker.write_text("1")
        raise RuntimeError("transient failure")
    return {"x": x}


def broken(x: int, out: str) -> dict[str, int]:
    raise ValueError(f"job {x} cannot work")


def slow_square(x: int, out: str) -> dict[str, int]:
    """``square``, a little later: a sweep of these can be killed half-way."""
    import time

    time.sleep(0.3)
    return square(x, out)


def process_id(x: int, out: str) -> dict[str, int]:
    """The id of the process that ran the job."""
    import os

    return {"x": x, "pid": os.getpid()}
