"""Notebook times: each notebook executed top to bottom, at the smoke budget and at its defaults.

The test suite runs every notebook at the smoke budget (``MIXEDTRAFFIC_SMOKE=1``) without a time
limit; the budgets a workshop needs (a notebook at its default parameters in about two minutes
on a laptop CPU) are measured here instead. For each notebook it prints the wall time of the
whole run and of its slowest cell, the CPU time the kernel (and any process it started) used,
and the load of the machine before and after. Measure the budgets on a quiet machine: under load
both times grow, the CPU time too (torch's threads spin while they wait for a core). On the
2-core machine at load 3–6, notebook 03 took 184 s wall and 119 s of CPU; quiet, 20 s and 27 s.

Run: ``python benchmarks/notebooks.py [--budgets smoke default] [--only 03 05]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import nbformat
import psutil
from nbclient import NotebookClient

FOLDER = Path(__file__).resolve().parent.parent / "notebooks"


def _cpu_seconds(process: psutil.Process) -> float:
    """User + system CPU time of a process and of its finished and running children [s]."""
    total = 0.0
    times = process.cpu_times()
    total += times.user + times.system + times.children_user + times.children_system
    for child in process.children(recursive=True):
        try:
            times = child.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def run(path: Path, smoke: bool) -> tuple[float, float, int, float]:
    """Wall time of the whole notebook [s], of its slowest cell [s], that cell's index, and the
    kernel's CPU time [s]."""
    notebook = nbformat.read(path, as_version=4)
    times: list[float] = []
    with tempfile.TemporaryDirectory() as out:
        environment = {
            "MIXEDTRAFFIC_OUT": out,
            "MPLBACKEND": "module://matplotlib_inline.backend_inline",
        }
        if smoke:
            environment["MIXEDTRAFFIC_SMOKE"] = "1"
        saved = {key: os.environ.get(key) for key in [*environment, "MIXEDTRAFFIC_SMOKE"]}
        os.environ.pop("MIXEDTRAFFIC_SMOKE", None)
        os.environ.update(environment)
        try:
            client = NotebookClient(
                notebook,
                timeout=1800,
                kernel_name="python3",
                resources={"metadata": {"path": str(path.parent)}},
            )
            start = time.perf_counter()
            with client.setup_kernel():
                assert client.km is not None
                kernel = psutil.Process(client.km.provisioner.pid)  # type: ignore[union-attr]
                cpu_start = _cpu_seconds(kernel)
                for index, cell in enumerate(notebook.cells):
                    began = time.perf_counter()
                    client.execute_cell(cell, index)
                    times.append(time.perf_counter() - began)
                cpu = _cpu_seconds(kernel) - cpu_start
            total = time.perf_counter() - start
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
    slowest = max(range(len(times)), key=times.__getitem__)
    return total, times[slowest], slowest, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--budgets", nargs="+", choices=["smoke", "default"], default=["smoke", "default"]
    )
    parser.add_argument("--only", nargs="*", default=[], help="notebook numbers, e.g. 03 05")
    args = parser.parse_args()
    paths = sorted(FOLDER.glob("[0-9][0-9]-*.ipynb"))
    if args.only:
        paths = [p for p in paths if p.name[:2] in args.only]
    print("load average (1, 5, 15 min):", ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    print(
        f"{'notebook':36s} {'budget':8s} {'total s':>8s} {'slowest cell s':>15s} "
        f"{'kernel CPU s':>13s}"
    )
    for path in paths:
        for budget in args.budgets:
            total, slowest, index, cpu = run(path, smoke=budget == "smoke")
            print(
                f"{path.stem:36s} {budget:8s} {total:8.1f} {slowest:10.1f} (#{index:2d}) "
                f"{cpu:13.1f}",
                flush=True,
            )
    print("load average (1, 5, 15 min):", ", ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
