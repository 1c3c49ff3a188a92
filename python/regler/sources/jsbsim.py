"""Flights from JSBSim (PyPI ``jsbsim``, the flight dynamics of FlightGear) as vehicle motion:
the aircraft trimmed, then flown through a named manoeuvre, its specific force at the pilot
and its body rates recorded every JSBSim step, converted from JSBSim's body axes (x forward,
y right, z down; the specific force in g) to regler's vehicle frame (x forward, y left, z up;
m/s²) and resampled to a fixed step.

``python -m regler.sources.jsbsim NAME OUT.csv [SECONDS]`` writes the vehicle CSV
``regler cue --vehicle`` reads; :func:`to_vehicle_frame` is the conversion alone.
The properties read (JSBSim's names): ``accelerations/n-pilot-{x,y,z}-norm`` (the specific
force at the pilot's eye point over g, body axes; about (0, 0, −1) in level flight) and
``velocities/{p,q,r}-rad_sec`` (body rates).
"""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Callable, Dict, Tuple

import numpy as np

from regler.sources.resample import FRD_TO_FLU, command_line, length, to_grid, write_csv  # noqa: F401 (write_csv re-exported)

G = 9.80665
"""JSBSim's g (m/s²), by which its ``n-pilot-*-norm`` are normalised."""

FORCE = ("accelerations/n-pilot-x-norm", "accelerations/n-pilot-y-norm", "accelerations/n-pilot-z-norm")
RATES = ("velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec")


def to_vehicle_frame(n_pilot: np.ndarray, pqr: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """JSBSim's specific force at the pilot (``n_pilot`` (N, 3), in g, body axes FRD) and body
    rates (``pqr`` (N, 3), rad/s, FRD) as regler's specific force (m/s², FLU: (0, 0, +g) in
    level flight) and angular velocity (rad/s, FLU)."""
    n = np.asarray(n_pilot, dtype=float)
    w = np.asarray(pqr, dtype=float)
    return n * G * FRD_TO_FLU, w * FRD_TO_FLU


# ----------------------------------------------------------------------------- manoeuvres


def _pulse(t: float, start: float, width: float) -> float:
    """+1 over [start, start + width), −1 over the next width, 0 elsewhere: a doublet."""
    if start <= t < start + width:
        return 1.0
    if start + width <= t < start + 2 * width:
        return -1.0
    return 0.0


# Each flight: (initial conditions, JSBSim trim mode, default seconds, control schedule).
# The schedule sets commands on top of the trimmed ones: f(t, trimmed) -> {property: value}.
Schedule = Callable[[float, Dict[str, float]], Dict[str, float]]

_CRUISE = {"ic/h-sl-ft": 3000.0, "ic/vc-kts": 100.0, "ic/gamma-deg": 0.0, "ic/phi-deg": 0.0}
_TRIM_FULL, _TRIM_GROUND, _TRIM_TURN = 1, 2, 5

FLIGHTS: Dict[str, Tuple[Dict[str, float], int, float, Schedule, str]] = {
    "level": (_CRUISE, _TRIM_FULL, 30.0, lambda t, c: {}, "straight and level at 3000 ft, 100 kt"),
    "climb": (
        {**_CRUISE, "ic/vc-kts": 75.0, "ic/gamma-deg": 3.0},
        _TRIM_FULL,
        30.0,
        lambda t, c: {},
        "a steady 3° climb at 75 kt",
    ),
    "turn-30": ({**_CRUISE, "ic/phi-deg": 30.0}, _TRIM_TURN, 30.0, lambda t, c: {}, "a steady coordinated 30° banked turn at 100 kt"),
    "turn-45": ({**_CRUISE, "ic/phi-deg": 45.0}, _TRIM_TURN, 30.0, lambda t, c: {}, "a steady coordinated 45° banked turn at 100 kt"),
    "aileron-doublet": (
        _CRUISE,
        _TRIM_FULL,
        20.0,
        lambda t, c: {"fcs/aileron-cmd-norm": c["fcs/aileron-cmd-norm"] + 0.3 * _pulse(t, 2.0, 1.0)},
        "level, then the aileron 0.3 right for 1 s and left for 1 s (at 2 s)",
    ),
    "elevator-doublet": (
        _CRUISE,
        _TRIM_FULL,
        20.0,
        lambda t, c: {"fcs/elevator-cmd-norm": c["fcs/elevator-cmd-norm"] - 0.15 * _pulse(t, 2.0, 1.0)},
        "level, then the elevator 0.15 up for 1 s and down for 1 s (at 2 s)",
    ),
    "turbulence": (
        {**_CRUISE, "atmosphere/turb-type": 3.0, "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps": 30.0, "atmosphere/turbulence/milspec/severity": 3.0},
        _TRIM_FULL,
        30.0,
        lambda t, c: {},
        "level at 100 kt in moderate turbulence (MIL-F-8785C Dryden, JSBSim's turb-type 3, severity 3)",
    ),
    "take-off": (
        {"ic/h-agl-ft": 0.0, "ic/vc-kts": 0.0, "ic/theta-deg": 0.0, "ic/phi-deg": 0.0, "ic/psi-true-deg": 0.0},
        _TRIM_GROUND,
        20.0,
        lambda t, c: {"fcs/throttle-cmd-norm": 1.0},
        "full throttle from rest on the runway, rotation at 55 kt to 8° of pitch, the climb-out",
    ),
}
"""The named flights: initial conditions, trim mode, default length (s), controls, what."""


@contextlib.contextmanager
def _quiet():
    """JSBSim's C++ banner and trim report (written to the process's standard output) kept
    out of ours."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def fly(name: str, seconds: float | None = None, dt: float = 0.004, aircraft: str = "c172p", seed: int = 1) -> Dict[str, np.ndarray]:
    """Fly ``name`` (one of :data:`FLIGHTS`) in JSBSim for ``seconds`` (the flight's default if
    None) and return its vehicle motion every ``dt`` s (``t``, ``f``, ``omega``, regler's frame);
    ``seed`` is JSBSim's random seed (the turbulence). ``f`` is the specific force as the CSV
    holds it, gravity included; the Python cueing functions (``regler.washout``,
    ``regler.cue_score``) take it less gravity: ``f - (0, 0, G)``."""
    import jsbsim  # an optional dependency: only this function needs it

    seconds = length("flight", name, FLIGHTS, seconds, 2)
    ic, trim, _, schedule, _ = FLIGHTS[name]
    with _quiet():
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model(aircraft):
            raise ValueError(f"JSBSim has no aircraft {aircraft!r}")
        fdm.set_dt(1.0 / 120.0)
        fdm["simulation/randomseed"] = seed
        for k, v in ic.items():
            if not k.startswith("atmosphere/"):
                fdm[k] = v
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/mixture-cmd-norm"] = 1.0
        fdm.do_trim(trim)
        # Turbulence (set after the trim, which it would upset), from a fixed seed.
        for k, v in ic.items():
            if k.startswith("atmosphere/"):
                fdm[k] = v
    trimmed = {k: fdm[k] for k in ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm", "fcs/throttle-cmd-norm")}
    t0 = fdm.get_sim_time()
    # The trimmed state at t = 0, then every JSBSim step to `seconds` and one beyond it.
    t, n, w = [0.0], [[fdm[p] for p in FORCE]], [[fdm[p] for p in RATES]]
    rotated = False
    while t[-1] < seconds:
        s = fdm.get_sim_time() - t0
        for k, v in schedule(s, trimmed).items():
            fdm[k] = v
        if name == "take-off":
            # Rotation at 55 kt, then the pitch held at 8° (a pilot's proportional and rate
            # feedback on the elevator; nose up is negative).
            rotated = rotated or fdm["velocities/vc-kts"] >= 55.0
            if rotated:
                e = -0.1 + 0.04 * (fdm["attitude/theta-deg"] - 8.0) + 0.3 * fdm["velocities/q-rad_sec"]
                fdm["fcs/elevator-cmd-norm"] = float(np.clip(e, -1.0, 1.0))
        if not fdm.run():
            raise RuntimeError(f"JSBSim stopped at {s:.2f} s of {name!r}")
        t.append(fdm.get_sim_time() - t0)
        n.append([fdm[p] for p in FORCE])
        w.append([fdm[p] for p in RATES])
    f, omega = to_vehicle_frame(np.array(n), np.array(w))
    m = to_grid(np.array(t), f, omega, dt, 0.0)
    keep = m["t"] <= seconds + 1e-9
    return {k: v[keep] for k, v in m.items()}


if __name__ == "__main__":
    catalogue = {k: f"{v[4]} ({v[2]:.0f} s)" for k, v in FLIGHTS.items()}
    command_line("regler.sources.jsbsim", "flown in JSBSim's Cessna 172 (c172p)", catalogue, fly)
