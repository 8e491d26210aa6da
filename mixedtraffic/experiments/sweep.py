"""Sweep runner: every study of paper §9 is a list of independent jobs, run locally or on Ray.

A :class:`Job` names a function (``"module:function"``) and its keyword arguments. The runner
executes each job once, writes what it returns to ``<out>/jobs/<job name>/result.json``, and
skips jobs whose result already exists, so an interrupted sweep resumes where it stopped.

Backends:

- ``"local"`` (default): a process pool of ``workers`` processes on this machine;
- ``"ray"``: the same jobs as Ray tasks (``pip install mixedtraffic[cluster]``), on a running
  cluster (``address="auto"`` or ``"ray://host:port"``) or on a local instance (``address=None``).
  Each job asks for ``job.resources`` (``{"num_cpus": 1}`` by default). Retries and scheduling
  are Ray's own (``max_retries``, ``retry_exceptions``).

A job that still fails after its retries writes ``error.json`` (the exception and traceback)
instead of ``result.json``; the other jobs go on, and :class:`SweepReport` lists the failures.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from tqdm import tqdm

__all__ = ["Job", "SweepReport", "run_jobs"]

Backend = Literal["local", "ray"]


@dataclass(frozen=True)
class Job:
    """One independent unit of a study.

    :param name: unique name, also the job's result folder (letters, digits, ``-_.=``)
    :param fn: ``"package.module:function"``, called as ``fn(**kwargs, out=folder)``
    :param kwargs: JSON-serialisable keyword arguments
    :param resources: Ray resources of the job, e.g. ``{"num_cpus": 1}``
    """

    name: str
    fn: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    resources: dict[str, float] = field(default_factory=lambda: {"num_cpus": 1})

    def __post_init__(self) -> None:
        allowed = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.=")
        if not self.name or not set(self.name) <= allowed:
            raise ValueError(f"job name={self.name!r} may hold only letters, digits and -_.=")
        if ":" not in self.fn:
            raise ValueError(f"fn={self.fn!r} must be 'package.module:function'")


@dataclass
class SweepReport:
    """What a sweep did: results by job name, failures by job name, skipped (already done)."""

    results: dict[str, Any] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures


def _resolve(path: str) -> Callable[..., Any]:
    module, _, name = path.partition(":")
    function: Callable[..., Any] = getattr(importlib.import_module(module), name)
    return function


def execute_job(job: Job, out: str) -> Any:
    """Run one job and write its result (used by both backends)."""
    folder = Path(out) / "jobs" / job.name
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    result = _resolve(job.fn)(**job.kwargs, out=str(folder))
    payload = {"job": asdict(job), "seconds": time.perf_counter() - started, "result": result}
    temporary = folder / "result.json.tmp"
    temporary.write_text(json.dumps(payload, indent=2, default=str))
    os.replace(temporary, folder / "result.json")  # atomic: a result is whole or absent
    (folder / "error.json").unlink(missing_ok=True)
    return result


def _record_failure(job: Job, out: Path, error: BaseException) -> str:
    folder = out / "jobs" / job.name
    folder.mkdir(parents=True, exist_ok=True)
    text = "".join(traceback.format_exception(error))
    (folder / "error.json").write_text(json.dumps({"job": asdict(job), "error": text}, indent=2))
    return f"{type(error).__name__}: {error}"


def load_result(out: str | Path, name: str) -> Any | None:
    """The stored result of job ``name``, or None if it has not finished.

    A result file that cannot be read (damaged on disk, or written by hand) counts as not
    finished: it is renamed to ``result.json.corrupt`` with a warning, and the job runs again.
    """
    path = Path(out) / "jobs" / name / "result.json"
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())["result"]
    except (ValueError, KeyError, TypeError) as error:
        path.replace(path.with_name("result.json.corrupt"))
        warnings.warn(
            f"{str(path)!r} is unreadable ({error}); job {name!r} runs again", stacklevel=2
        )
        return None


def run_jobs(
    jobs: Sequence[Job],
    out: str | Path,
    backend: Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    retries: int = 1,
    progress: bool = True,
) -> SweepReport:
    """Run ``jobs`` (skipping finished ones) and collect their results.

    :param out: the study's output folder
    :param backend: "local" (process pool) or "ray"
    :param workers: processes of the local pool (default: CPU count); with "ray", the CPUs of a
        local Ray instance (ignored when ``address`` is given)
    :param address: Ray cluster address; None starts a local instance
    :param retries: extra attempts for a failing job
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend={backend!r} must be 'local' or 'ray'")
    if retries < 0:
        raise ValueError(f"retries={retries!r} must be >= 0")
    names = [job.name for job in jobs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"job names must be unique; repeated: {duplicates}")
    out = Path(out)
    report = SweepReport()
    pending = []
    for job in jobs:
        done = load_result(out, job.name)
        if done is not None:
            report.results[job.name] = done
            report.skipped.append(job.name)
        else:
            pending.append(job)
    bar = tqdm(
        total=len(jobs), initial=len(report.skipped), desc="sweep jobs", disable=not progress
    )
    if backend == "local":
        _run_local(pending, out, workers, retries, report, bar)
    else:
        _run_ray(pending, out, workers, address, retries, report, bar)
    bar.close()
    return report


def _die_with_parent(parent: int) -> None:
    """Pool worker start-up: on Linux, the kernel sends the worker SIGTERM when the sweep's
    process (``parent``) dies, killed or not, so no orphan goes on training and writing results."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent:  # the parent died before prctl: do not outlive it
        os._exit(1)


def _run_local(
    jobs: list[Job], out: Path, workers: int | None, retries: int, report: SweepReport, bar: Any
) -> None:
    """Run ``jobs`` on at most ``workers`` processes, each job in a process of its own.

    A worker that runs job after job keeps what each training leaves allocated (replay buffers,
    allocator arenas, caches): one peaked at 16.8 GiB over six transfer jobs of 1,000 episodes,
    where one 10,000-episode training peaks at 2.3 GiB. So every job gets a fresh single-worker
    pool (forked where the platform forks, so scripts need no ``__main__`` guard), and its memory
    goes back to the system when it ends.
    """
    if not jobs:
        return
    attempts = dict.fromkeys((job.name for job in jobs), 0)
    waiting = list(jobs)
    limit = workers or os.cpu_count() or 1
    running: dict[Future[Any], tuple[Job, ProcessPoolExecutor]] = {}
    try:
        while waiting or running:
            while waiting and len(running) < limit:
                job = waiting.pop(0)
                pool = ProcessPoolExecutor(
                    max_workers=1, initializer=_die_with_parent, initargs=(os.getpid(),)
                )
                running[pool.submit(execute_job, job, str(out))] = (job, pool)
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                job, pool = running.pop(future)
                pool.shutdown(wait=True)
                try:
                    report.results[job.name] = future.result()
                except Exception as error:  # noqa: BLE001 - recorded, the sweep goes on
                    attempts[job.name] += 1
                    if attempts[job.name] <= retries:
                        waiting.insert(0, job)
                        continue
                    report.failures[job.name] = _record_failure(job, out, error)
                bar.update()
    finally:
        for _, pool in running.values():
            pool.shutdown(wait=True, cancel_futures=True)


def _run_ray(
    jobs: list[Job],
    out: Path,
    workers: int | None,
    address: str | None,
    retries: int,
    report: SweepReport,
    bar: Any,
) -> None:
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            "backend='ray' needs Ray: pip install 'mixedtraffic[cluster]'"
        ) from error
    if not jobs:
        return
    started_here = not ray.is_initialized()
    if started_here:
        if address is None:
            ray.init(
                num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False
            )
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(execute_job)
        refs = {
            remote.options(
                num_cpus=job.resources.get("num_cpus", 1),
                resources={
                    k: v for k, v in job.resources.items() if k not in ("num_cpus", "num_gpus")
                }
                or None,
                num_gpus=job.resources.get("num_gpus", 0),
                max_retries=retries,
                retry_exceptions=True,
            ).remote(job, str(out)): job
            for job in jobs
        }
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                job = refs.pop(ref)
                try:
                    report.results[job.name] = ray.get(ref)
                except Exception as error:  # noqa: BLE001 - recorded, the sweep goes on
                    cause = getattr(error, "cause", None) or error
                    report.failures[job.name] = _record_failure(job, out, cause)
                bar.update()
    finally:
        if started_here:
            ray.shutdown()
