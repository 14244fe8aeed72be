"""docs/projections.md's "Adding a projection" is true: its code is the shipped code, and its example runs."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _blocks() -> list[str]:
    text = (ROOT / "docs" / "projections.md").read_text()
    section = text[text.index("### Adding a projection"):text.index("## Stitching")]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_the_worked_example_is_the_shipped_module_and_registry_line():
    direction, line, example = _blocks()
    assert direction in (ROOT / "projections" / "proj" / "cylindrical.py").read_text()
    assert line in (ROOT / "projections" / "proj" / "__init__.py").read_text()


def test_the_run_time_example_runs_and_prints_what_it_says():
    example = _blocks()[2]
    run = subprocess.run([sys.executable, "-c", example], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    said = re.search(r"# (.*): right of centre", example).group(1)
    assert run.stdout.strip() == said
