"""Benchmark: does cooperation decide the mission, and does the reward pay for it? (scripted AVs)

Before any learning, scripted AV policies show what the environment, the safety mask and the
reward make of cooperation. For merge and exit under aggressive, moderate, conservative and
mixed HVs, with the env's default safety mask on, each policy drives every AV for the same
seeded episodes, in one or more disjoint seed blocks (``--seed``: the first seed of each block;
block b runs seeds ``b, b + 1, ..., b + episodes - 1``; default the blocks 0 and 500000, every
target must hold on each). Printed per cell, with 95 % intervals (Wilson for rates, t for means):

- C_AV % (episodes with a crash an AV is involved in), C_HV % (crash episodes with HVs only),
  MF % (missions not accomplished), DT (m);
- no-safe % (episodes in which the mask left some AV with no safe action at some decision) and
  the share of AV decisions the mask replaced;
- the mean discounted (γ = 0.95) episode return per AV under the default reward at
  φ = 0°, 45° and 90° (``cos φ · ego + sin φ · social`` from ``info["reward_terms"]``: the
  scripted policies do not depend on φ, so one rollout gives all three).

Random AVs also run without the mask (``random/no-mask``), for the mask's crash reduction.
The checks at the end compare the figures of each block with the targets of the issue on
safety and cooperation on fresh seeds: gap-opening AV-involved C ≤ 0.5 %, MF ≤ 3 % and no-safe
≤ 0.5 %; random AVs with the mask AV-involved C ≤ 1 %; blocking MF ≥ 60 % under aggressive HVs;
and the reward ordering at φ = 45° and φ = 0°.

``--safety`` replaces the mask's parameters (a JSON dict of :class:`SafetyMask` fields), to
compare predictions on the same episodes. Each cell is written to ``--out`` (one JSON file) as
soon as it is done; a rerun skips the cells already there with the same episodes and
``--safety``, so an interrupted run resumes. Run::

    python benchmarks/cooperation.py          # 200 episodes per cell, 2 blocks, 2 processes
    python benchmarks/cooperation.py --episodes 20 --seed 710000 --scenarios merge \
        --behaviours aggressive
    python benchmarks/cooperation.py --episodes 100 --seed 900000 --behaviours aggressive \
        --policies gap-opening random --safety '{"others": "constant"}' \
        --out benchmark-output/coop-constant
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from mixedtraffic import policies
from mixedtraffic.evaluation.metrics import evaluate, mean_interval
from mixedtraffic.evaluation.metrics import wilson_interval as rate
from mixedtraffic.rewards import SVOReward
from mixedtraffic.viz.human_driving import RandomPolicy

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


def run_cell(
    scenario: str,
    behaviour: str,
    policy: str,
    episodes: int,
    seed: int,
    safety: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate one (scenario, behaviour, policy) cell; a JSON-friendly dict of its figures.

    :param safety: SafetyMask parameters that replace the env's defaults (``--safety``)
    """
    masked = not policy.endswith("no-mask")
    config: dict[str, Any] = {"behaviour": behaviour}
    if safety:
        config["safety"] = dict(safety)
    if not masked:
        config["safety"] = None
    report = evaluate(
        make_policy(policy, seed),
        f"mixedtraffic/{scenario}-v0",
        config,
        episodes,
        seed,
        safe=masked,
    )
    decisions = sum(r.steps for r in report.records) * len(report.records[0].returns)
    cell: dict[str, Any] = {
        "scenario": scenario,
        "behaviour": behaviour,
        "policy": policy,
        "episodes": episodes,
        "seed": seed,
        "safety": safety or {},
        "crashes": sum(r.crashed for r in report.records),
        "av_crashes": sum(r.av_crashed for r in report.records),
        "no_safe_action": sum(r.no_safe_action > 0 for r in report.records),
        "crash_seeds": [r.seed for r in report.records if r.crashed],
        "hv_only_crash_seeds": [r.seed for r in report.records if r.crashed and not r.av_crashed],
        "no_safe_action_seeds": [r.seed for r in report.records if r.no_safe_action],
        "failures": sum(r.mission_failed for r in report.records),
        "DT": [report.distance.value, report.distance.low, report.distance.high],
        "interventions": sum(r.interventions for r in report.records),
        "decisions": decisions,
    }
    for phi in PHIS:
        c, s = SVOReward.from_degrees(phi).weights  # exactly (1, 0) and (0, 1) at 0° and 90°
        per_episode = [
            float(
                np.mean(
                    c * np.asarray(r.discounted["ego"]) + s * np.asarray(r.discounted["social"])
                )
            )
            for r in report.records
        ]
        estimate = mean_interval(per_episode)
        cell[f"R{phi}"] = [estimate.value, estimate.low, estimate.high]
    return cell


def cell_path(out: Path, scenario: str, behaviour: str, policy: str, seed: int) -> Path:
    return out / f"{scenario}-{behaviour}-{policy.replace('/', '-')}-{seed}.json"


def triple(values: list[float], digits: int = 1) -> str:
    value, low, high = values
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def print_table(cells: list[dict[str, Any]]) -> None:
    header = (
        f"{'scenario':8} {'behaviour':12} {'policy':15} {'seeds':>8} {'C_AV %':>18} {'C_HV %':>18} "
        f"{'MF %':>18} {'DT m':>16} {'no-safe %':>18} {'mask %':>7} "
        + " ".join(f"{f'R({phi}°)':>20}" for phi in PHIS)
    )
    print(header)
    print("-" * len(header))
    for cell in cells:
        n = cell["episodes"]
        share = 100 * cell["interventions"] / max(cell["decisions"], 1)
        print(
            f"{cell['scenario']:8} {cell['behaviour']:12} {cell['policy']:15} {cell['seed']:>8} "
            f"{str(rate(cell['av_crashes'], n)):>18} "
            f"{str(rate(cell['crashes'] - cell['av_crashes'], n)):>18} "
            f"{str(rate(cell['failures'], n)):>18} {triple(cell['DT'], 0):>16} "
            f"{str(rate(cell['no_safe_action'], n)):>18} {share:7.2f} "
            + " ".join(f"{triple(cell[f'R{phi}']):>20}" for phi in PHIS)
        )


def checks(cells: list[dict[str, Any]]) -> list[tuple[str, bool]]:
    """The targets of the issue on safety and cooperation on fresh seeds, per seed block."""
    by = {(c["scenario"], c["behaviour"], c["policy"], c["seed"]): c for c in cells}
    results: list[tuple[str, bool]] = []
    for (scenario, behaviour, policy, seed), cell in sorted(by.items()):
        n = cell["episodes"]
        where = f"{scenario}/{behaviour} seeds {seed}+"
        av_c = 100 * cell["av_crashes"] / n
        if policy == "gap-opening":
            mf, unsafe = 100 * cell["failures"] / n, 100 * cell["no_safe_action"] / n
            results.append(
                (f"{where}: gap-opening AV-involved C {av_c:.1f} % <= 0.5 %", av_c <= 0.5)
            )
            results.append((f"{where}: gap-opening MF {mf:.1f} % <= 3 %", mf <= 3))
            results.append(
                (
                    f"{where}: gap-opening no safe action in {unsafe:.1f} % of episodes <= 0.5 %",
                    unsafe <= 0.5,
                )
            )
        if policy == "random":
            results.append(
                (f"{where}: random AVs with the mask, AV-involved C {av_c:.1f} % <= 1 %", av_c <= 1)
            )
        if policy == "blocking" and behaviour == "aggressive":
            mf = 100 * cell["failures"] / n
            results.append((f"{where}: blocking MF {mf:.1f} % >= 60 %", mf >= 60))
        if policy in COOPERATIVE:
            for foil in UNCOOPERATIVE:
                other = by.get((scenario, behaviour, foil, seed))
                if other is None:
                    continue
                for phi, wanted in ((45, True), (0, False)):
                    mine, theirs = cell[f"R{phi}"][0], other[f"R{phi}"][0]
                    verb = "out-earns" if mine > theirs else "does not out-earn"
                    results.append(
                        (
                            f"{where}: at φ = {phi}° {policy} ({mine:.1f}) {verb} {foil} "
                            f"({theirs:.1f})"
                            f"{'' if wanted else ' (wanted: not)'}",
                            (mine > theirs) == wanted,
                        )
                    )
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=200, help="seeded episodes per cell")
    parser.add_argument(
        "--seed", type=int, nargs="+", default=[0, 500_000],
        help="first seed of each seed block (blocks must not overlap)",
    )
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument("--behaviours", nargs="+", default=list(BEHAVIOURS), choices=BEHAVIOURS)
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument(
        "--safety", type=json.loads, default={},
        help='SafetyMask parameters for the masked cells, JSON (e.g. \'{"others": "constant"}\')',
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("benchmark-output/cooperation"),
        help="folder of the per-cell JSON files",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.jobs < 1:
        parser.error("--episodes and --jobs must be >= 1")
    starts = sorted(args.seed)
    if any(start < 0 for start in starts):
        parser.error(f"--seed {starts}: seeds must be >= 0")
    if any(b - a < args.episodes for a, b in zip(starts, starts[1:], strict=False)):
        parser.error(f"--seed {starts}: blocks of {args.episodes} episodes overlap")
    args.out.mkdir(parents=True, exist_ok=True)
    wanted = [
        (s, b, p, seed)
        for seed in starts
        for s in args.scenarios
        for b in args.behaviours
        for p in args.policies
    ]
    cells: dict[tuple[str, str, str, int], dict[str, Any]] = {}
    todo = []
    for key in wanted:
        path = cell_path(args.out, *key)
        if path.exists():
            cell = json.loads(path.read_text())
            if cell["episodes"] == args.episodes and cell.get("safety", {}) == args.safety:
                cells[key] = cell
                continue
        todo.append(key)
    print(
        f"{len(wanted)} cells, {len(cells)} already in {args.out}, {len(todo)} to run", flush=True
    )
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {
            pool.submit(run_cell, *key[:3], args.episodes, key[3], args.safety): key for key in todo
        }
        for done, future in enumerate(as_completed(futures), start=1):
            key = futures[future]
            cell = future.result()
            cell_path(args.out, *key).write_text(json.dumps(cell, indent=1))
            cells[key] = cell
            print(f"[{done}/{len(todo)}] {'/'.join(map(str, key))}", flush=True)
    ordered = [cells[key] for key in wanted]
    print()
    print_table(ordered)
    print()
    for cell in ordered:  # the episodes to replay (mixedtraffic evaluate --scripted ... --seed S)
        if cell["policy"] in COOPERATIVE and (cell["crash_seeds"] or cell["no_safe_action_seeds"]):
            print(
                f"{cell['scenario']}/{cell['behaviour']}/{cell['policy']} seeds {cell['seed']}+: "
                f"crash episodes {cell['crash_seeds']} (HV-only {cell['hv_only_crash_seeds']}), "
                f"no safe action {cell['no_safe_action_seeds']}"
            )
    print()
    verdicts = checks(ordered)
    for text, ok in verdicts:
        print(f"{'PASS' if ok else 'MISS'}  {text}")
    print(f"\n{sum(ok for _, ok in verdicts)} of {len(verdicts)} targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
