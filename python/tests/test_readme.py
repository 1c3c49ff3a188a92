"""The README's Python example runs as written, and prints what it says."""

from __future__ import annotations

import re

import numpy as np

from conftest import REPO


def readme_example() -> str:
    text = (REPO / "README.md").read_text()
    m = re.search(r"<!-- python-example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its python-example block"
    return m.group(1)


def test_readme_example_runs(capsys):
    ns: dict = {}
    exec(compile(readme_example(), "README.md (python example)", "exec"), ns)
    assert ns["J"].shape == (100_000, 6, 6) and ns["T"].shape == (100_000, 4, 4)
    out = ns["out"]
    assert np.all(np.abs(out.qd) <= ns["m"].max_velocity)
    summary = ns["r"]["summary"]
    assert summary["contact_cycles"] == 0 and summary["max_pos_error_after_1s"] < 0.05
    assert "mm," in capsys.readouterr().out
