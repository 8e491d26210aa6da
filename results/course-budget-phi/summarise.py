"""Per-seed and over-seed figures of the course-budget φ study (merge and exit).

Run: ``python results/course-budget-phi/summarise.py``. It reads the test summaries and
validation curves here and, where the same command was run before, those of
``results/phi-family`` (training seed 7, every φ) and ``results/exit-course-budget`` (exit,
φ = 0° and 45°, seeds 8-11).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

HERE = Path(__file__).parent
RESULTS = HERE.parent
SEEDS = (7, 8, 9, 10, 11)
BLOCKS = (100000, 500000)
PHIS = {"merge": (0, 45, 60, 90), "exit": (0, 45, 60, 90)}
FRESH = (12, 13, 14, 15, 16)  # training seeds of the check of φ = 90° against φ = 0°
T975 = {4: 2.7764451051977987, 9: 2.2621571627409915}  # Student t, 97.5 % quantile, by dof


def run_dir(scenario: str, phi: int, seed: int) -> Path:
    """Where the run's records are."""
    if seed == 7:
        return RESULTS / f"phi-family/runs/{scenario}-phi{phi}"
    if scenario == "exit" and phi in (0, 45) and seed in SEEDS:
        return RESULTS / f"exit-course-budget/runs/exit-phi{phi}-s{seed}"
    return HERE / f"runs/{scenario}-phi{phi}-s{seed}"


def test(scenario: str, phi: int, seed: int, block: int) -> dict:
    if seed == 7:
        path = RESULTS / f"phi-family/tests/{scenario}-phi{phi}-aggressive-{block}"
    elif scenario == "exit" and phi in (0, 45) and seed in SEEDS:
        path = RESULTS / f"exit-course-budget/tests/exit-phi{phi}-s{seed}-aggressive-{block}"
    else:
        path = HERE / f"tests/{scenario}-phi{phi}-s{seed}-aggressive-{block}"
    return json.loads((path / "summary.json").read_text())


def pooled(scenario: str, phi: int, seed: int) -> tuple[float, float, list[float], float]:
    """Test MF and C [%] over both blocks, MF per block, and the mean distance DT [m]."""
    tests = [test(scenario, phi, seed, block) for block in BLOCKS]
    episodes = sum(t["episodes"] for t in tests)
    mf = sum(t["MF"] * t["episodes"] for t in tests) / episodes
    crash = sum(t["C"] * t["episodes"] for t in tests) / episodes
    distance = sum(t["DT"] * t["episodes"] for t in tests) / episodes
    return mf, crash, [t["MF"] for t in tests], distance


def validation_score(scenario: str, phi: int, seed: int) -> float:
    """The chosen checkpoint's validation score (MF + C averaged over the validation
    behaviours, seeds 300000..., the lower the better)."""
    with open(run_dir(scenario, phi, seed) / "validation.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["best"] == "1"]
    return float(rows[-1]["score"])


def wall_minutes(scenario: str, phi: int, seed: int) -> float:
    """The training command's wall time [min] (``/usr/bin/time -v`` in ``train.log``)."""
    for line in (run_dir(scenario, phi, seed) / "train.log").read_text().splitlines():
        if "Elapsed (wall clock)" in line:
            parts = [float(p) for p in line.rsplit(" ", 1)[1].split(":")]
            seconds = sum(p * 60**i for i, p in enumerate(reversed(parts)))
            return seconds / 60
    raise ValueError(f"no wall time in the train.log of {scenario} φ={phi} seed {seed}")


def interval(values: list[float]) -> tuple[float, float, float, float]:
    """Mean, its 95 % t interval over the seeds, and the standard deviation."""
    n = len(values)
    mean = sum(values) / n
    sd = (sum((v - mean) ** 2 for v in values) / (n - 1)) ** 0.5
    half = T975[n - 1] * sd / n**0.5
    return mean, mean - half, mean + half, sd


def main() -> None:
    for scenario, phis in PHIS.items():
        print(f"\n{scenario}: test MF % per seed (blocks 100000 / 500000), aggressive HVs\n")
        print("| φ | " + " | ".join(f"seed {s}" for s in SEEDS) + " | mean [95 % t] | sd | "
              "seeds ≤ 10 % | C % mean (max) | DT m | validation score (mean) "
              "| gap to φ=0 [95 % t] | train min (range) |")
        print("|---" * (len(SEEDS) + 9) + "|")
        egoistic = [pooled(scenario, 0, s)[0] for s in SEEDS]
        for phi in phis:
            cells = [pooled(scenario, phi, s) for s in SEEDS]
            mfs = [c[0] for c in cells]
            mean, low, high, sd = interval(mfs)
            valid = sum(validation_score(scenario, phi, s) for s in SEEDS) / len(SEEDS)
            per_seed = " | ".join(f"{c[0]:.1f} ({c[2][0]:.0f} / {c[2][1]:.0f})" for c in cells)
            if phi == 0:
                gap = "–"
            else:
                gaps = [m - e for m, e in zip(mfs, egoistic, strict=True)]
                g_mean, g_low, g_high, _ = interval(gaps)
                gap = f"{g_mean:+.1f} [{g_low:+.1f}, {g_high:+.1f}]"
            crashes = [c[1] for c in cells]
            walls = [wall_minutes(scenario, phi, s) for s in SEEDS]
            print(
                f"| {phi}° | {per_seed} | {mean:.1f} [{low:.1f}, {high:.1f}] | {sd:.1f} "
                f"| {sum(m <= 10 for m in mfs)} of 5 | {sum(crashes) / len(crashes):.1f} "
                f"({max(crashes):.1f}) | {sum(c[3] for c in cells) / len(cells):.0f} | {valid:.1f} "
                f"| {gap} | {min(walls):.1f}–{max(walls):.1f} |"
            )


EXTRA = (  # (scenario, φ, what, behaviour, mask): 100 episodes from seed 100000 per seed
    ("merge", 90, "MF", "moderate", True),
    ("merge", 0, "MF", "moderate", True),
    ("merge", 90, "MF", "conservative", True),
    ("merge", 0, "MF", "conservative", True),
    ("merge", 90, "C", "aggressive", False),
    ("merge", 45, "C", "aggressive", False),
    ("exit", 90, "MF", "moderate", True),
    ("exit", 90, "MF", "conservative", True),
    ("exit", 90, "C", "aggressive", False),
)


def extra_cells() -> None:
    """Other behaviours, and the mask off at test (``extra/``)."""
    print("\nother behaviours and the mask off at test: 100 episodes from seed 100000 per seed\n")
    print("| scenario | φ | HVs | mask | measure | " + " | ".join(f"seed {s}" for s in SEEDS)
          + " | mean [95 % t] |")
    print("|---" * (len(SEEDS) + 6) + "|")
    for scenario, phi, what, behaviour, mask in EXTRA:
        values = []
        for seed in SEEDS:
            name = f"{scenario}-phi{phi}-s{seed}-{behaviour}{'' if mask else '-nomask'}-100000"
            values.append(json.loads((HERE / "extra" / name / "summary.json").read_text())[what])
        mean, low, high, _ = interval(values)
        shown = " | ".join(f"{v:.0f}" for v in values)
        print(f"| {scenario} | {phi}° | {behaviour} | {'on' if mask else 'off'} | {what} % "
              f"| {shown} | {mean:.1f} [{low:.1f}, {high:.1f}] |")


def fresh_seeds() -> None:
    """φ = 90° against φ = 0° on the training seeds ``FRESH`` (after φ was chosen on 7-11)."""
    print("\nfresh training seeds 12-16: test MF % (blocks 100000 / 500000), aggressive HVs\n")
    print("| scenario | φ | " + " | ".join(f"seed {s}" for s in FRESH)
          + " | mean [95 % t] | sd | C % mean | seeds 7-16: mean [95 % t], sd | gap to φ=0, 7-16 |")
    print("|---" * (len(FRESH) + 7) + "|")
    for scenario in PHIS:
        both = {phi: [pooled(scenario, phi, s) for s in FRESH] for phi in (0, 90)}
        every = {phi: [pooled(scenario, phi, s)[0] for s in SEEDS + FRESH] for phi in (0, 90)}
        for phi, cells in both.items():
            mfs = [c[0] for c in cells]
            mean, low, high, sd = interval(mfs)
            m10, l10, h10, sd10 = interval(every[phi])
            gap = "–"
            if phi:
                g = [a - b for a, b in zip(every[90], every[0], strict=True)]
                g_mean, g_low, g_high, _ = interval(g)
                gap = f"{g_mean:+.1f} [{g_low:+.1f}, {g_high:+.1f}], min {-max(g):.0f} pp"
            shown = " | ".join(f"{c[0]:.1f} ({c[2][0]:.0f} / {c[2][1]:.0f})" for c in cells)
            print(f"| {scenario} | {phi}° | {shown} | {mean:.1f} [{low:.1f}, {high:.1f}] "
                  f"| {sd:.1f} | {sum(c[1] for c in cells) / len(cells):.1f} "
                  f"| {m10:.1f} [{l10:.1f}, {h10:.1f}], sd {sd10:.1f} | {gap} |")


if __name__ == "__main__":
    main()
    if (HERE / "extra").is_dir():
        extra_cells()
    if all((HERE / f"runs/{sc}-phi90-s{s}").is_dir() for sc in PHIS for s in FRESH):
        fresh_seeds()
