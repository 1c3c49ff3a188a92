"""IMU samples at any spacing to vehicle motion at a fixed step: linear interpolation onto a
grid from the first sample, then a centred moving average (edges held) that takes out the
vibration no cabin renders and the vestibular models barely pass. Shared by every source."""

from __future__ import annotations

import sys
from typing import Callable, Dict, Optional

import numpy as np

HEADER = "t_s,fx_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s"

FRD_TO_FLU = np.array([1.0, -1.0, -1.0])
"""A vector in body axes x forward, y right, z down (JSBSim's, SAE's) times this is the same
vector in regler's vehicle frame (x forward, y left, z up)."""


def to_grid(t_s: np.ndarray, f: np.ndarray, omega: np.ndarray, dt: float, smooth_s: float) -> Dict[str, np.ndarray]:
    """``t_s`` (N,) strictly increasing seconds, ``f`` and ``omega`` (N, 3) already in the
    vehicle frame (FLU): ``t`` from 0 every ``dt``, ``f`` and ``omega`` on it."""
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("the time stamps must be at least two, strictly increasing")
    f, w = np.asarray(f, dtype=float), np.asarray(omega, dtype=float)
    if f.shape != (len(t), 3) or w.shape != (len(t), 3):
        raise ValueError(f"specific force and angular velocity must have shape ({len(t)}, 3), got {f.shape} and {w.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w)) and np.all(np.isfinite(t))):
        raise ValueError("the samples must be finite")
    if not (dt > 0 and smooth_s >= 0):
        raise ValueError(f"dt must be > 0 and smooth_s >= 0, got {dt} and {smooth_s}")
    t = t - t[0]
    grid = np.arange(0.0, t[-1] + 1e-12, dt)
    # (+ 0.0: no negative zeros in the file.)
    fg = np.column_stack([np.interp(grid, t, f[:, i]) + 0.0 for i in range(3)])
    wg = np.column_stack([np.interp(grid, t, w[:, i]) + 0.0 for i in range(3)])
    width = int(round(smooth_s / dt))
    if width > 1:
        kernel = np.ones(width) / width

        def smooth(x: np.ndarray) -> np.ndarray:
            # Edge samples repeated, so that the ends are not pulled toward zero.
            pad = np.concatenate([np.full(width, x[0]), x, np.full(width, x[-1])])
            return np.convolve(pad, kernel, mode="same")[width:-width]

        fg = np.column_stack([smooth(fg[:, i]) for i in range(3)])
        wg = np.column_stack([smooth(wg[:, i]) for i in range(3)])
    return {"t": grid, "f": fg, "omega": wg}


def write_csv(motion: Dict[str, np.ndarray], path: str) -> None:
    """Write vehicle motion (``t``, ``f``, ``omega``) as the CSV ``regler cue --vehicle`` reads."""
    data = np.column_stack([motion["t"], motion["f"], motion["omega"]])
    np.savetxt(path, data, delimiter=",", header=HEADER, comments="", fmt="%.6f")


def length(kind: str, name: str, catalogue: Dict, seconds: Optional[float], default_at: int) -> float:
    """The length (s) of the named motion `name` of `catalogue`: `seconds`, or its default (at
    `default_at` of its entry); a ValueError naming what is wrong (an unknown `kind`, a length
    that is not positive)."""
    if name not in catalogue:
        raise ValueError(f"unknown {kind} {name!r} (one of {', '.join(catalogue)})")
    seconds = catalogue[name][default_at] if seconds is None else float(seconds)
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive number, got {seconds}")
    return seconds


def command_line(module: str, what: str, catalogue: Dict[str, str], make: Callable[[str, Optional[float]], Dict[str, np.ndarray]]) -> None:
    """``python -m MODULE NAME OUT.csv [SECONDS]`` for a source of named motions: `catalogue`
    (name → what it is) for the usage, `make(name, seconds or None)` the motion it writes."""
    if len(sys.argv) not in (3, 4) or sys.argv[1] not in catalogue:
        width = max(map(len, catalogue)) + 1
        lines = "\n".join(f"  {k:<{width}}{v}" for k, v in catalogue.items())
        sys.exit(f"usage: python -m {module} NAME OUT.csv [SECONDS]\nNAME, {what}:\n{lines}")
    motion = make(sys.argv[1], float(sys.argv[3]) if len(sys.argv) == 4 else None)
    write_csv(motion, sys.argv[2])
    print(f"wrote {sys.argv[2]}: {sys.argv[1]}, {motion['t'][-1]:.1f} s")
