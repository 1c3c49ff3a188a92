"""The experiments from Python: start-pose search and the amplitude table."""

from __future__ import annotations

import numpy as np
import pytest

import regler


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
