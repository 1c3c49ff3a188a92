"""The experiments from Python: start-pose search and the amplitude table."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import regler
from conftest import MODELS, regler_binary


def test_startpose_climbs_from_the_wrist_singularity():
    r = regler.startpose(start="wrist")
    h = r["history"]
    assert r["converged"] and len(h) > 10
    assert h[-1] > 100 * max(h[0], 1e-12)
    assert r["value"] == h[-1]
    m = regler.Model.kr500()
    # The cabin stays level, and the search lands inside the ranges.
    pose = m.pose(r["q"])
    assert abs(pose[3]) < 1e-6 and abs(pose[4]) < 1e-6
    assert m.within_range(r["q"])
    assert regler.startpose(start=list(r["q"]))["value"] >= r["value"] * (1 - 1e-9)
    with pytest.raises(ValueError, match="start `knee` is not wrist, elbow"):
        regler.startpose(start="knee")


def test_amplitude_table_for_one_direction():
    cells = regler.amplitude(axes="z", fixed_gains=True)
    assert [c["objective"] for c in cells] == ["none", "omega", "omega_nk", "omega_prime"]
    for c in cells:
        assert c["axis"] == 2 and 0 < c["amplitude"] <= 1.5 and c["simulations"] > 3
    # k_g = 0 without a gradient, the given kg otherwise.
    assert [c["k_g"] for c in cells] == [0.0, 0.1, 0.1, 0.1]
    with pytest.raises(ValueError, match="axes: `w` is not one of"):
        regler.amplitude(axes="w")


def test_amplitude_and_sweep_run_on_the_eight_axis_rail_model_as_the_cli_does(tmp_path):
    # The CLI's amplitude and sweep run 7- and 8-joint arms; the package gives the same cells.
    rail = MODELS / "kr500_rail.urdf"
    m = regler.Model.from_urdf(rail)
    cells = regler.amplitude(m, axes="z", fixed_gains=True)
    r = subprocess.run(
        [str(regler_binary()), "amplitude", "--model", str(rail), "--axes", "z", "--fixed-gains", "--out", str(tmp_path / "a")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    cli = json.loads((tmp_path / "a" / "amplitude.json").read_text())["cells"]
    assert [(c["objective"], c["amplitude"], c["simulations"]) for c in cells] == [
        (c["objective"], c["amplitude"], c["simulations"]) for c in cli
    ]
    assert 0.05 < cells[0]["amplitude"] < 1.5
    s = regler.sweep({"k1": [500.0, 20000.0]}, model=m, trajectory="eq10", duration=4.0)
    one = regler.simulate(model=m, k1=500.0, trajectory="eq10", duration=4.0)["summary"]
    assert s["min_omega_prime"][0] == one["min_omega_prime"] and s["min_omega_prime"][0] != s["min_omega_prime"][1]
    with pytest.raises(regler.ReglerError, match="this model has 8 joints: .* startpose runs 6-joint arms"):
        regler.startpose(m)
