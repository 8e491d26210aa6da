"""The README's ten-line example runs as printed and shows what its text promises."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

README = Path(__file__).parent.parent / "README.md"


def test_the_ten_line_example_merges_without_a_crash() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    example = next(b for b in blocks if "gym.make" in b and "env.step" in b)
    namespace: dict[str, Any] = {"print": lambda *args: None}
    exec(compile(example, "README.md", "exec"), namespace)
    info = namespace["info"]
    assert info["mission"]["status"] == "accomplished"
    assert info["crashed"] == ()
    assert len(info["agents_rewards"]) == 4
