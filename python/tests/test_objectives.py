"""Objectives and their gradients from Python: central finite differences, batched = single."""

from __future__ import annotations

import numpy as np
import pytest

import regler
from conftest import random_configurations

NAMES = ["omega", "omega-nk", "omega-prime", "yoshikawa", "centre", "p", "det"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("task", ["5d", "6d", "position"])
def test_gradient_matches_central_differences(name, task):
    m = regler.Model.kr500()
    qs = random_configurations(m, 50, seed=11)
    h = 1e-6
    for q in qs:
        v, g = m.objective(name, q, task=task)
        fd = np.array(
            [(m.objective(name, q + h * e, task=task)[0] - m.objective(name, q - h * e, task=task)[0]) / (2 * h) for e in np.eye(6)]
        )
        # Truncation ~h²·f''' (relative), rounding ~ε·|f|/h (absolute: 1e-10 for |f| ≈ 1).
        scale = max(1e-12, np.abs(fd).max())
        assert np.abs(g - fd).max() <= 1e-5 * scale + 1e-9 * max(1.0, abs(v)), (name, task, q, g, fd)


def test_batched_equals_one_by_one_and_runs_in_parallel():
    m = regler.Model.kr500()
    qs = random_configurations(m, 5000, seed=12)  # many rows: the parallel path
    values, grads = m.objective("omega-prime", qs, k1=1000.0, k2=5.0)
    assert values.shape == (5000,) and grads.shape == (5000, 6)
    for i in (0, 1234, 4999):
        v, g = m.objective("omega-prime", qs[i], k1=1000.0, k2=5.0)
        assert v == values[i] and np.array_equal(g, grads[i])
    poses = m.pose(qs)
    assert poses.shape == (5000, 6)
    assert np.array_equal(poses[77], m.pose(qs[77]))
    fk = m.fk(qs)
    assert np.array_equal(fk[77][:3, 3], poses[77][:3])


def test_k1_and_k2_change_omega_prime():
    m = regler.Model.kr500()
    q = np.radians([0, -60, 60, 0, 30, 0])
    a = m.objective("omega-prime", q)[0]
    b = m.objective("omega-prime", q, k1=10.0)[0]
    assert a != b and 0 < b < a <= 1


def test_wrong_shapes_and_names_are_clear_errors():
    m = regler.Model.kr500()
    with pytest.raises(ValueError, match=r"q must have shape \(6,\) or \(N, 6\) \(rad\), got \[3\]"):
        m.pose(np.zeros(3))
    with pytest.raises(ValueError, match=r"got \[2, 5\]"):
        m.jacobian(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="frame `elbow` is not one of tool"):
        m.fk(np.zeros(6), frame="elbow")
    with pytest.raises(ValueError, match="objective: `speed` is not one of none, omega"):
        m.objective("speed", np.zeros(6))
    with pytest.raises(ValueError, match="task `7d`"):
        m.objective("omega", np.zeros(6), task="7d")


def test_outside_a_range_the_limit_objectives_are_nan_and_bad_sharpness_is_refused():
    m = regler.Model.kr500()
    lo, hi = m.ranges.T
    inside = np.radians([0, -60, 60, 0, 30, 0])
    outside = inside.copy()
    outside[4] = hi[4] + 0.3  # A5 17° beyond its upper limit
    for name in ["p", "omega", "omega-nk", "omega-prime"]:
        v, g = m.objective(name, outside)
        assert np.isnan(v) and np.isnan(g).all(), name
        v, g = m.objective(name, inside)
        assert np.isfinite(v) and np.isfinite(g).all(), name
    # D and the range-free objectives stay defined; a batch mixes NaN and numbers row by row.
    for name in ["det", "yoshikawa"]:
        assert np.isfinite(m.objective(name, outside)[0]), name
    vs, gs = m.objective("omega-prime", np.stack([inside, outside]))
    assert np.isfinite(vs[0]) and np.isnan(vs[1]) and np.isfinite(gs[0]).all() and np.isnan(gs[1]).all()
    # The Controller's checks of k1 and k2.
    for kw, bad in [({"k2": -5.0}, "k2"), ({"k1": float("inf")}, "k1"), ({"k1": 0.0}, "k1"), ({"k2": float("nan")}, "k2")]:
        with pytest.raises(ValueError, match=f"{bad} must be a finite positive number"):
            m.objective("omega-prime", inside, **kw)
    with pytest.raises(ValueError, match="k1 must be a finite positive number"):
        m.objective("omega-nk", inside, k1=-1.0)
