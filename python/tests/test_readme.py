"""The README's and the Python guide's examples run as written and print what they say; every
relative link of the README and the guides resolves."""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import REPO

DOCUMENTS = ["README.md", *sorted(str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.md"))]


def python_blocks(relative: str) -> list:
    text = (REPO / relative).read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)


def guide_example() -> str:
    text = (REPO / "docs" / "python.md").read_text()
    m = re.search(r"<!-- python-example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert m, "docs/python.md lost its python-example block"
    return m.group(1)


def test_the_python_guide_example_runs(capsys):
    ns: dict = {}
    exec(compile(guide_example(), "docs/python.md (python example)", "exec"), ns)
    assert ns["J"].shape == (100_000, 6, 6) and ns["T"].shape == (100_000, 4, 4)
    out = ns["out"]
    assert np.all(np.abs(out.qd) <= ns["m"].max_velocity)
    summary = ns["r"]["summary"]
    assert summary["contact_cycles"] == 0 and summary["max_pos_error_after_1s"] < 0.05
    assert "mm," in capsys.readouterr().out


def test_the_readme_start_for_programmers_runs():
    (block,) = python_blocks("README.md")
    ns: dict = {}
    exec(compile(block, "README.md (python start)", "exec"), ns)
    m, q, out = ns["m"], ns["q"], ns["out"]
    # One cycle toward a pose 10 mm ahead: a step inside the limits, toward it.
    assert np.all(np.abs(out.qd) <= m.max_velocity) and np.linalg.norm(out.q - q) > 0
    assert m.pose(out.q)[0] > m.pose(q)[0]


@pytest.mark.parametrize("relative", DOCUMENTS)
def test_every_relative_link_resolves(relative):
    path = REPO / relative
    links = re.findall(r"\]\(([^)\s]+)\)", path.read_text())
    local = [l.split("#")[0] for l in links if not re.match(r"[a-z]+:", l) and not l.startswith("#")]
    missing = [l for l in local if l and not (path.parent / l).exists()]
    assert not missing, f"{relative}: {missing}"
    if relative == "README.md":
        assert len(path.read_text().splitlines()) <= 150
