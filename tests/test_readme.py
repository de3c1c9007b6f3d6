"""The README's Python example runs and its claims hold."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python example"
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102
    assert abs(float(namespace["q"]) - 0.1006) < 5e-5  # type: ignore[arg-type]


def test_readme_starts_with_the_two_commands() -> None:
    text = README.read_text()
    first = re.search(r"```bash\n(.*?)```", text, flags=re.S)
    assert first is not None
    lines = [ln for ln in first.group(1).splitlines() if ln and not ln.startswith("#")]
    assert len(lines) == 2
    assert "scripts/setup.sh" in lines[0]
    assert "scripts/test.sh" in lines[1]
    assert "scripts/test.sh" in (README.parent / ".ci" / "run").read_text()
