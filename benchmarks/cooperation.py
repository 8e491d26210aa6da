"""Benchmark: does cooperation decide the mission, and does the reward pay for it? (scripted AVs)

Before any learning, scripted AV policies show what the environment, the safety mask and the
reward make of cooperation. For merge and exit under aggressive, moderate, conservative and
mixed HVs, with the env's default safety mask on, each policy drives every AV for the same
seeded episodes (seeds ``--seed``, ``--seed + 1``, ...). Printed per cell, with 95 % intervals
(Wilson for rates, t for means):

- C % (episodes with a crash of any vehicle), MF % (missions not accomplished), DT (m);
- the share of AV decisions the mask replaced;
- the mean discounted (γ = 0.95) episode return per AV under the default reward at
  φ = 0°, 45° and 90° (``cos φ · ego + sin φ · social`` from ``info["reward_terms"]``: the
  scripted policies do not depend on φ, so one rollout gives all three).

Random AVs also run without the mask (``random/no-mask``), for the mask's crash reduction.
The checks at the end compare the figures with the targets of the cooperation issue
(gap-opening MF ≤ 2 % and C ≤ 0.5 %, blocking MF ≥ 60 % under aggressive HVs, the mask
replacing < 5 % of gap-opening's decisions, random AVs with the mask ≥ 80 % fewer crash episodes
than without, and the reward ordering at φ = 45° and φ = 0°).

Each cell is written to ``--out`` (one JSON file) as soon as it is done; a rerun skips the cells
already there, so an interrupted run resumes. Run::

    python benchmarks/cooperation.py                      # 200 episodes per cell, 2 processes
    python benchmarks/cooperation.py --episodes 20 --scenarios merge --behaviours aggressive
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from mixedtraffic import policies
from mixedtraffic.evaluation.metrics import evaluate, mean_interval
from mixedtraffic.evaluation.metrics import wilson_interval as rate
from mixedtraffic.rewards import SVOReward
from mixedtraffic.viz.traffic import RandomPolicy

SCENARIOS = ("merge", "exit")
BEHAVIOURS = ("aggressive", "moderate", "conservative", "mixed")
PHIS = (0, 45, 90)  # [°]
POLICIES = (
    "random",
    "random/no-mask",
    "keep-headway",
    "yielding",
    "blocking",
    "gap-opening",
    "escorting",
    "driving-fast",
)
COOPERATIVE = ("gap-opening", "yielding")
UNCOOPERATIVE = ("blocking", "escorting", "driving-fast")


def make_policy(name: str, seed: int) -> Any:
    """The scripted policy called ``name``."""
    scripted = {
        "keep-headway": "KeepHeadway",
        "yielding": "Yielding",
        "blocking": "Blocking",
        "gap-opening": "GapOpening",
        "escorting": "Escorting",
        "driving-fast": "DrivingFast",
    }
    if name.startswith("random"):
        return RandomPolicy(seed)
    return getattr(policies, scripted[name])()


def run_cell(scenario: str, behaviour: str, policy: str, episodes: int, seed: int) -> dict[str, Any]:
    """Evaluate one (scenario, behaviour, policy) cell; a JSON-friendly dict of its figures."""
    masked = not policy.endswith("no-mask")
    config: dict[str, Any] = {"behaviour": behaviour}
    if not masked:
        config["safety"] = None
    report = evaluate(
        make_policy(policy, seed), f"mixedtraffic/{scenario}-v0", config, episodes, seed, safe=masked
    )
    decisions = sum(r.steps for r in report.records) * len(report.records[0].returns)
    cell: dict[str, Any] = {
        "scenario": scenario,
        "behaviour": behaviour,
        "policy": policy,
        "episodes": episodes,
        "seed": seed,
        "crashes": sum(r.crashed for r in report.records),
        "failures": sum(r.mission_failed for r in report.records),
        "DT": [report.distance.value, report.distance.low, report.distance.high],
        "interventions": sum(r.interventions for r in report.records),
        "decisions": decisions,
    }
    for phi in PHIS:
        c, s = SVOReward.from_degrees(phi).weights  # exactly (1, 0) and (0, 1) at 0° and 90°
        per_episode = [
            float(np.mean(c * np.asarray(r.discounted["ego"]) + s * np.asarray(r.discounted["social"])))
            for r in report.records
        ]
        estimate = mean_interval(per_episode)
        cell[f"R{phi}"] = [estimate.value, estimate.low, estimate.high]
    return cell


def cell_path(out: Path, scenario: str, behaviour: str, policy: str) -> Path:
    return out / f"{scenario}-{behaviour}-{policy.replace('/', '-')}.json"


def triple(values: list[float], digits: int = 1) -> str:
    value, low, high = values
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def print_table(cells: list[dict[str, Any]]) -> None:
    header = (
        f"{'scenario':8} {'behaviour':12} {'policy':15} {'C %':>18} {'MF %':>18} {'DT m':>20} "
        f"{'mask %':>7} " + " ".join(f"{f'R({phi}°)':>20}" for phi in PHIS)
    )
    print(header)
    print("-" * len(header))
    for cell in cells:
        n = cell["episodes"]
        share = 100 * cell["interventions"] / max(cell["decisions"], 1)
        print(
            f"{cell['scenario']:8} {cell['behaviour']:12} {cell['policy']:15} "
            f"{str(rate(cell['crashes'], n)):>18} {str(rate(cell['failures'], n)):>18} "
            f"{triple(cell['DT'], 0):>20} {share:7.2f} "
            + " ".join(f"{triple(cell[f'R{phi}']):>20}" for phi in PHIS)
        )


def checks(cells: list[dict[str, Any]]) -> list[tuple[str, bool]]:
    """The targets of the cooperation issue, each with its verdict."""
    by = {(c["scenario"], c["behaviour"], c["policy"]): c for c in cells}
    results: list[tuple[str, bool]] = []
    for (scenario, behaviour, policy), cell in sorted(by.items()):
        n = cell["episodes"]
        if policy == "gap-opening":
            mf, c = 100 * cell["failures"] / n, 100 * cell["crashes"] / n
            share = 100 * cell["interventions"] / max(cell["decisions"], 1)
            results.append((f"{scenario}/{behaviour}: gap-opening MF {mf:.1f} % <= 2 %", mf <= 2))
            results.append((f"{scenario}/{behaviour}: gap-opening C {c:.1f} % <= 0.5 %", c <= 0.5))
            results.append((f"{scenario}/{behaviour}: mask replaces {share:.2f} % < 5 % of gap-opening's decisions", share < 5))
        if policy == "blocking" and behaviour == "aggressive":
            mf = 100 * cell["failures"] / n
            results.append((f"{scenario}/aggressive: blocking MF {mf:.1f} % >= 60 %", mf >= 60))
        if policy == "random" and (scenario, behaviour, "random/no-mask") in by:
            bare = by[(scenario, behaviour, "random/no-mask")]["crashes"]
            reduction = 100 * (1 - cell["crashes"] / bare) if bare else math.nan
            results.append(
                (f"{scenario}/{behaviour}: random AVs, crash episodes {bare} -> {cell['crashes']} with the mask "
                 f"({reduction:.0f} % fewer, >= 80 %)", bool(bare) and reduction >= 80)
            )
        if policy in COOPERATIVE:
            for foil in UNCOOPERATIVE:
                other = by.get((scenario, behaviour, foil))
                if other is None:
                    continue
                for phi, wanted in ((45, True), (0, False)):
                    mine, theirs = cell[f"R{phi}"][0], other[f"R{phi}"][0]
                    verb = "out-earns" if mine > theirs else "does not out-earn"
                    results.append(
                        (f"{scenario}/{behaviour}: at φ = {phi}° {policy} ({mine:.1f}) {verb} {foil} ({theirs:.1f})"
                         f"{'' if wanted else ' (wanted: not)'}", (mine > theirs) == wanted)
                    )
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200, help="seeded episodes per cell")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument("--behaviours", nargs="+", default=list(BEHAVIOURS), choices=BEHAVIOURS)
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--out", type=Path, default=Path("benchmark-output/cooperation"), help="folder of the per-cell JSON files")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.jobs < 1:
        parser.error("--episodes and --jobs must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    wanted = [(s, b, p) for s in args.scenarios for b in args.behaviours for p in args.policies]
    cells: dict[tuple[str, str, str], dict[str, Any]] = {}
    todo = []
    for key in wanted:
        path = cell_path(args.out, *key)
        if path.exists():
            cell = json.loads(path.read_text())
            if cell["episodes"] == args.episodes and cell["seed"] == args.seed:
                cells[key] = cell
                continue
        todo.append(key)
    print(f"{len(wanted)} cells, {len(cells)} already in {args.out}, {len(todo)} to run", flush=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(run_cell, *key, args.episodes, args.seed): key for key in todo}
        for done, future in enumerate(as_completed(futures), start=1):
            key = futures[future]
            cell = future.result()
            cell_path(args.out, *key).write_text(json.dumps(cell, indent=1))
            cells[key] = cell
            print(f"[{done}/{len(todo)}] {'/'.join(key)}", flush=True)
    ordered = [cells[key] for key in wanted]
    print()
    print_table(ordered)
    print()
    verdicts = checks(ordered)
    for text, ok in verdicts:
        print(f"{'PASS' if ok else 'MISS'}  {text}")
    print(f"\n{sum(ok for _, ok in verdicts)} of {len(verdicts)} targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
