"""regler.sweep locally and on a Dask LocalCluster of 2 workers: the same numbers, cell for cell."""

from __future__ import annotations

import numpy as np
import pytest
from dask.distributed import Client, LocalCluster

import regler

GRID = {"k1": [500.0, 20000.0], "kg": [0.05, 0.1, 0.2]}
OPTIONS = dict(trajectory="eq10", duration=4.0)


def test_sweep_local_matches_single_simulations():
    r = regler.sweep(GRID, **OPTIONS)
    assert list(r["k1"]) == [500.0, 500.0, 500.0, 20000.0, 20000.0, 20000.0]
    assert list(r["kg"]) == [0.05, 0.1, 0.2] * 2
    one = regler.simulate(k1=20000.0, kg=0.1, **OPTIONS)["summary"]
    assert r["max_pos_error_after_1s"][4] == one["max_pos_error_after_1s"]
    assert r["contact_cycles"][4] == one["contact_cycles"]
    # The cells differ: the grid reached the controller.
    assert len(set(r["min_omega_prime"])) > 1


def test_sweep_on_a_dask_cluster_equals_the_local_run():
    local = regler.sweep(GRID, **OPTIONS)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as client:
        remote = regler.sweep(GRID, client=client, chunk=2, model=regler.Model.kr500(), **OPTIONS)
        ran_on = client.run(lambda: regler.__version__)
    assert len(ran_on) == 2
    assert local.keys() == remote.keys()
    for k in local:
        assert np.array_equal(local[k], remote[k]), k


def test_sweep_errors():
    with pytest.raises(ValueError, match="unknown sweep parameter `speed`"):
        regler.sweep({"speed": [1.0]})
    with pytest.raises(ValueError, match="grid is empty"):
        regler.sweep({})
    with pytest.raises(regler.ReglerError, match="k2 has no effect on objective omega"):
        regler.sweep({"k2": [1.0]}, objective="omega", duration=1.0)
