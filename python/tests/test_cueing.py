"""Motion cueing from Python: scenarios, the washout, the score, tuning locally and on Dask."""

from __future__ import annotations

import numpy as np
import pytest
from dask.distributed import Client, LocalCluster

import regler


def test_washout_and_score_from_python_agree_with_the_expected_physics():
    v = regler.vehicle_scenario("take-off")
    assert v["acc"].shape == (len(v["t"]), 3) and v["acc"][-1, 0] == 2.5
    poses = regler.washout(v["acc"], v["omega"], tilt_scale=1.0)
    assert poses.shape == (len(v["t"]), 6)
    # Nose up for a forward acceleration, at most 2.5°/s, back at the neutral position.
    assert poses[-1, 4] < 0 and np.abs(np.diff(poses[:, 4])).max() / 0.004 <= np.radians(2.5) * (1 + 1e-9)
    assert np.linalg.norm(poses[-1, :3] - [1.74, -0.01, 3.95]) < 0.01
    s = regler.cue_score(v["acc"], v["omega"], poses)
    fx = s["channels"][0]
    assert fx["name"] == "f_x" and fx["rms_error"] < 0.5 * fx["rms_vehicle"] and fx["correlation"] > 0.3
    assert fx["relative"] == pytest.approx(fx["rms_error"] / fx["rms_vehicle"]) and fx["active"]
    # Anchored: a cabin that never moves scores exactly 1, and the washout beats it.
    still = regler.cue_score(v["acc"], v["omega"], np.repeat(poses[:1], len(poses), axis=0))
    assert still["combined"] == pytest.approx(1.0, abs=1e-12) and s["combined"] < 1.0
    assert [c["name"] for c in s["channels"]] == ["f_x", "f_y", "f_z", "w_x", "w_y", "w_z"]
    with pytest.raises(TypeError, match="unknown field `tilt`"):
        regler.washout(v["acc"], v["omega"], tilt=1.0)
    with pytest.raises(ValueError, match=r"acc must have shape \(N, 3\)"):
        regler.washout(np.zeros((5, 2)), np.zeros((5, 3)))


GRID = {"translation_hp_omega": [1.5, 2.5], "tilt_scale": [0.5, 1.0]}


MPC_GRID = {"w_rotation": [200.0, 2000.0]}


def test_tuning_locally_and_on_dask_gives_the_same_best():
    local = regler.tune_washout(GRID, scenarios=["braking", "take-off"], dt=0.012)
    assert local["best"] is not None and np.nanmin(local["scores"]) == local["score"]
    local_mpc = regler.tune_mpc(MPC_GRID, scenarios=["braking"], dt=0.012)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        remote = regler.tune_washout(GRID, scenarios=["braking", "take-off"], dt=0.012, client=client)
        remote_mpc = regler.tune_mpc(MPC_GRID, scenarios=["braking"], dt=0.012, client=client)
    assert remote["best"] == local["best"]
    assert np.array_equal(np.nan_to_num(remote["scores"], nan=-1), np.nan_to_num(local["scores"], nan=-1))
    assert remote_mpc["best"] == local_mpc["best"] and np.array_equal(remote_mpc["scores"], local_mpc["scores"])
    # On the braking, the better MPC weights beat the washout tuned on the same grid.
    washout_braking = regler.tune_washout(GRID, scenarios=["braking"], dt=0.012)["score"]
    assert local_mpc["score"] < washout_braking, (local_mpc["score"], washout_braking)


def test_mpc_from_python_stays_in_its_bounds_and_beats_the_default_washout_on_take_off():
    v = regler.vehicle_scenario("take-off", 0.012)
    poses, times = regler.mpc_cue(v["acc"], v["omega"], 0.012)
    assert poses.shape == (len(v["t"]), 6) and len(times) > 10
    assert np.abs(poses[:, :2] - [1.74, -0.01]).max() <= 0.3 + 0.02
    mpc = regler.cue_score(v["acc"], v["omega"], poses, 0.012)["combined"]
    wash = regler.cue_score(v["acc"], v["omega"], regler.washout(v["acc"], v["omega"], 0.012), 0.012)["combined"]
    assert mpc < wash, (mpc, wash)
    with pytest.raises(TypeError, match="unknown field `weights`"):
        regler.mpc_cue(v["acc"], v["omega"], 0.012, weights=1.0)
