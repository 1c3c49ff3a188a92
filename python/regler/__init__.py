"""regler: closed-loop, singularity-aware control of an industrial arm used as a motion
simulator (default: KUKA KR 500), from Python.

Units are SI everywhere: m, rad, s. Poses are (x, y, z, r, p, h) with ZYX Euler angles
(R = Rz(h)·Ry(p)·Rx(r)), all in the robot base frame. Joint arrays are (n,) for one
configuration or (N, n) for N of them (one per row); batched calls release the GIL and run on
all cores.

    >>> import regler, numpy as np
    >>> m = regler.Model.kr500()
    >>> m.pose(np.zeros(6)).shape
    (6,)

Errors from the Rust core (a bad model file, option or trajectory) raise
``regler.ReglerError`` (a ``ValueError``) carrying the core's message: file, line and field.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Dict, Iterable, Mapping, Optional

import numpy as np

from ._regler import (  # noqa: F401  (re-exported)
    Controller,
    Cycle,
    Model,
    ReglerError,
    __version__,
    amplitude_table as amplitude,
    simulate,
    startpose,
    sweep_cells as _sweep_cells,
    sweep_parameters as _sweep_parameters,
    trajectory,
    vehicle_scenario,
    washout,
    cue_score,
    cue_closed_loop,
    mpc_cue,
)

__all__ = [
    "Controller",
    "Cycle",
    "Model",
    "ReglerError",
    "amplitude",
    "simulate",
    "startpose",
    "sweep",
    "sweep_parameters",
    "trajectory",
    "vehicle_scenario",
    "washout",
    "cue_score",
    "cue_closed_loop",
    "mpc_cue",
    "tune_washout",
    "tune_mpc",
]


def sweep_parameters() -> list:
    """The controller options a sweep can vary (k, kg, kn, k1, k2, lambda_max, w0, ts)."""
    return list(_sweep_parameters())


def _run_chunk(cells: np.ndarray, names: list, model: Optional[Model], options: dict) -> list:
    """One chunk of sweep cells (runs on a Dask worker, or locally)."""
    return list(_sweep_cells(names, cells, model, **options))


def _grid_cells(grid: Mapping[str, Iterable[float]]) -> tuple:
    if not grid:
        raise ValueError("grid is empty: give at least one parameter with its values, e.g. {'k1': [1e3, 2e4]}")
    names = list(grid)
    known = sweep_parameters()
    for n in names:
        if n not in known:
            raise ValueError(f"unknown sweep parameter `{n}` (one of {', '.join(known)})")
    values = []
    for n in names:
        given = grid[n]
        if isinstance(given, (str, bytes)) or not isinstance(given, Iterable):
            raise TypeError(f"grid parameter `{n}`: expected a list or array of numbers, got {type(given).__name__} {given!r}")
        v = []
        for x in given:
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise TypeError(f"grid parameter `{n}`: expected numbers, got {type(x).__name__} {x!r}")
            v.append(float(x))
        if not v:
            raise ValueError(f"grid parameter `{n}` has no values")
        values.append(v)
    cells = np.array(list(itertools.product(*values)), dtype=float).reshape(-1, len(names))
    return names, cells


def sweep(
    grid: Mapping[str, Iterable[float]],
    model: Optional[Model] = None,
    client: Any = None,
    chunk: Optional[int] = None,
    **options: Any,
) -> Dict[str, np.ndarray]:
    """Simulate every cell of a grid of controller options, as ``regler sweep`` does.

    ``grid`` maps option names (see :func:`sweep_parameters`) to their values; cells are
    row-major (the last parameter varies fastest). ``options`` are those of
    :func:`simulate` (trajectory, duration, objective, …) for every cell.

    With ``client=None`` the cells run on this machine's cores. With a
    ``dask.distributed.Client`` they run on its cluster, in chunks of ``chunk`` cells
    (default: about four chunks per worker); the results are the same, cell for cell, as the
    local run's.

    Returns one array per parameter and one per numeric field of the run summary
    (``max_pos_error_after_1s`` in m, ``contact_cycles``, ``min_omega_prime``, …).
    """
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1):
        raise ValueError(f"chunk must be a positive whole number of cells, got {chunk!r}")
    names, cells = _grid_cells(grid)
    if client is None:
        summaries = _run_chunk(cells, names, model, options)
    else:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = chunk or max(1, math.ceil(len(cells) / (4 * workers)))
        parts = [cells[i : i + size] for i in range(0, len(cells), size)]
        futures = client.map(_run_chunk, parts, names=names, model=model, options=dict(options), pure=False)
        summaries = [s for part in client.gather(futures) for s in part]
    out: Dict[str, np.ndarray] = {n: cells[:, i].copy() for i, n in enumerate(names)}
    for key in summaries[0] if summaries else []:
        column = [s[key] for s in summaries]
        # None: nothing to measure in that cell (e.g. no cycle after the first second): NaN.
        numbers = [v for v in column if v is not None]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
            out[key] = np.array([np.nan if v is None else v for v in column], dtype=float if len(numbers) < len(column) else None)
    return out


def _cue_cell(point: dict, algorithm: str, scenarios: list, dt: float, max_travel: float) -> float:
    """Mean combined score of one parameter set of the cueing ``algorithm`` ("washout" or
    "mpc") over the built-in scenarios (made again where this runs: deterministic, and nothing
    large to ship to a worker), each scored on the cabin's actual path through the controller
    in closed loop (:func:`cue_closed_loop`); NaN if that path touches a joint range or leaves
    ``max_travel`` of the neutral pose in any of them."""
    total = 0.0
    for s in scenarios:
        v = vehicle_scenario(s, dt)
        if algorithm == "mpc":
            poses = mpc_cue(v["acc"], v["omega"], dt, **point)[0]
        else:
            poses = washout(v["acc"], v["omega"], dt, **point)
        e = cue_closed_loop(v["acc"], v["omega"], poses, dt)
        if e["contact_cycles"] > 0 or e["travel"] > max_travel:
            return float("nan")
        total += e["score"]
    return total / len(scenarios)


def _tune(algorithm: str, grid: Mapping[str, Iterable[float]], scenarios: Iterable[str], dt: float, max_travel: float, client: Any) -> Dict[str, Any]:
    """Every combination of ``grid`` through :func:`_cue_cell`, locally or on Dask."""
    import functools

    names = list(grid)
    points = [dict(zip(names, vals)) for vals in itertools.product(*[list(map(float, grid[n])) for n in names])]
    cell = functools.partial(_cue_cell, algorithm=algorithm, scenarios=list(scenarios), dt=dt, max_travel=max_travel)
    if client is None:
        scores = [cell(p) for p in points]
    else:
        scores = client.gather(client.map(cell, points, pure=False))
    scores = np.array(scores, dtype=float)
    best = int(np.nanargmin(scores)) if np.isfinite(scores).any() else None
    return {"best": points[best] if best is not None else None, "score": scores[best] if best is not None else float("nan"), "points": points, "scores": scores}


def tune_washout(
    grid: Mapping[str, Iterable[float]],
    scenarios: Iterable[str] = ("braking", "lane-change", "slalom", "sweep", "take-off"),
    dt: float = 0.004,
    max_travel: float = 0.5,
    client: Any = None,
) -> Dict[str, Any]:
    """Search washout parameters (``grid``: WashoutParams field → values, every combination)
    for the best mean perceived-motion score over ``scenarios``, each scored on the cabin's
    actual closed-loop path (1: a still cabin, 0: perfect), with that path off every joint
    range and within ``max_travel`` m of the neutral pose in every scenario. Locally, or on a
    Dask cluster with ``client`` (one task per parameter set; the same numbers either way).

    Returns ``best`` (the parameters), ``score``, and ``scores`` per tried point (NaN: on a
    joint range or out of the travel bound)."""
    return _tune("washout", grid, scenarios, dt, max_travel, client)


def tune_mpc(
    grid: Mapping[str, Iterable[float]],
    scenarios: Iterable[str] = ("braking", "lane-change", "slalom", "sweep", "take-off"),
    dt: float = 0.004,
    max_travel: float = 0.5,
    client: Any = None,
) -> Dict[str, Any]:
    """The same search for the MPC cueing (``grid``: MpcParams field → values, e.g.
    ``{"w_rotation": [200, 2000], "w_position": [1, 2]}``); each point is one MPC run per
    scenario, so a cluster pays off here."""
    return _tune("mpc", grid, scenarios, dt, max_travel, client)
