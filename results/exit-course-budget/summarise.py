"""Per-seed and over-seed figures of the exit course-budget runs.

Run: ``python results/exit-course-budget/summarise.py`` (reads the test summaries here and, for
training seed 7, those of ``results/phi-family``).
"""

import json
from pathlib import Path

HERE = Path(__file__).parent
SEEDS = (7, 8, 9, 10, 11)
BLOCKS = (100000, 500000)
T975_4 = 2.7764451051977987  # Student t, 97.5 % quantile, 4 degrees of freedom (5 seeds)


def test(seed: int, phi: int, block: int) -> dict:
    if seed == 7:  # the φ family's member
        path = HERE.parent / f"phi-family/tests/exit-phi{phi}-aggressive-{block}/summary.json"
    else:
        path = HERE / f"tests/exit-phi{phi}-s{seed}-aggressive-{block}/summary.json"
    return json.loads(path.read_text())


def pooled(seed: int, phi: int) -> tuple[float, float, list[float]]:
    """MF and C [%] over both blocks, and MF per block."""
    tests = [test(seed, phi, block) for block in BLOCKS]
    episodes = sum(t["episodes"] for t in tests)
    mf = sum(t["MF"] * t["episodes"] for t in tests) / episodes
    crash = sum(t["C"] * t["episodes"] for t in tests) / episodes
    return mf, crash, [t["MF"] for t in tests]


def interval(values: list[float]) -> tuple[float, float, float, float]:
    """Mean, its 95 % t interval over the seeds, and the standard deviation."""
    n = len(values)
    assert n == len(SEEDS)
    mean = sum(values) / n
    sd = (sum((v - mean) ** 2 for v in values) / (n - 1)) ** 0.5
    half = T975_4 * sd / n**0.5
    return mean, mean - half, mean + half, sd


def main() -> None:
    print(
        "| seed | social φ=45° MF % (blocks 100000 / 500000) | egoistic φ=0° MF % | gap pp "
        "| social C % | egoistic C % |"
    )
    gaps = []
    for seed in SEEDS:
        social, egoistic = pooled(seed, 45), pooled(seed, 0)
        gap = social[0] - egoistic[0]
        gaps.append(gap)
        print(
            f"| {seed} | {social[0]:.1f} ({social[2][0]:.0f} / {social[2][1]:.0f}) "
            f"| {egoistic[0]:.1f} ({egoistic[2][0]:.0f} / {egoistic[2][1]:.0f}) | {gap:+.1f} "
            f"| {social[1]:.1f} | {egoistic[1]:.1f} |"
        )
    for name, values in (
        ("social MF", [pooled(s, 45)[0] for s in SEEDS]),
        ("egoistic MF", [pooled(s, 0)[0] for s in SEEDS]),
        ("paired gap", gaps),
    ):
        mean, low, high, sd = interval(values)
        print(
            f"{name}: mean {mean:.1f} [{low:.1f}, {high:.1f}], sd {sd:.1f}, "
            f"range {min(values):.1f}..{max(values):.1f}"
        )
    print("seeds with gap <= -30 pp:", sum(g <= -30 for g in gaps), "of 5")


if __name__ == "__main__":
    main()
