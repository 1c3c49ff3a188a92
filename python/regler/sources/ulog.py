"""A PX4 flight log (ULog) as vehicle motion: the IMU's specific force and angular velocity of
the ``sensor_combined`` topic, from PX4's body frame (FRD: x forward, y right, z down) to the
vehicle frame regler uses (FLU: x forward, y left, z up), smoothed and resampled to a fixed
step.

Reading the file needs ``pyulog`` (``pip install pyulog``); :func:`to_vehicle` is the
conversion alone, on arrays.
"""

from __future__ import annotations

from typing import Dict

import numpy as np

HEADER = "t_s,fx_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s"


def to_vehicle(t_us: np.ndarray, accel_frd: np.ndarray, gyro_frd: np.ndarray, dt: float = 0.004, smooth_s: float = 0.1) -> Dict[str, np.ndarray]:
    """Samples of an IMU in FRD (``t_us``: time stamps in µs, any spacing; ``accel_frd``
    (N, 3): specific force in m/s², (0, 0, −9.81) at rest; ``gyro_frd`` (N, 3): rad/s) as
    vehicle motion in FLU every ``dt`` s from the first sample: ``t``, ``f`` (specific force,
    (0, 0, +9.81) at rest) and ``omega``. A centred moving average over ``smooth_s`` s (0: none)
    takes out the airframe's vibration, which no cabin renders and the vestibular models
    barely pass."""
    t = (np.asarray(t_us, dtype=float) - float(t_us[0])) * 1e-6
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t_us must be at least two strictly increasing time stamps")
    a, g = np.asarray(accel_frd, dtype=float), np.asarray(gyro_frd, dtype=float)
    if a.shape != (len(t), 3) or g.shape != (len(t), 3):
        raise ValueError(f"accel and gyro must have shape ({len(t)}, 3), got {a.shape} and {g.shape}")
    flu = np.array([1.0, -1.0, -1.0])
    grid = np.arange(0.0, t[-1] + 1e-12, dt)
    # (+ 0.0: no negative zeros in the file.)
    f = np.column_stack([np.interp(grid, t, a[:, i]) * flu[i] + 0.0 for i in range(3)])
    w = np.column_stack([np.interp(grid, t, g[:, i]) * flu[i] + 0.0 for i in range(3)])
    width = int(round(smooth_s / dt))
    if width > 1:
        kernel = np.ones(width) / width

        def smooth(x: np.ndarray) -> np.ndarray:
            # Edge samples repeated, so that the ends are not pulled toward zero.
            pad = np.concatenate([np.full(width, x[0]), x, np.full(width, x[-1])])
            return np.convolve(pad, kernel, mode="same")[width:-width]

        f = np.column_stack([smooth(f[:, i]) for i in range(3)])
        w = np.column_stack([smooth(w[:, i]) for i in range(3)])
    return {"t": grid, "f": f, "omega": w}


def write_csv(motion: Dict[str, np.ndarray], path: str) -> None:
    """Write vehicle motion (:func:`to_vehicle`'s dict) as the CSV ``regler cue --vehicle``
    reads."""
    data = np.column_stack([motion["t"], motion["f"], motion["omega"]])
    np.savetxt(path, data, delimiter=",", header=HEADER, comments="", fmt="%.6f")


def read(path: str, dt: float = 0.004, smooth_s: float = 0.1) -> Dict[str, np.ndarray]:
    """The ``sensor_combined`` topic of the ULog file ``path`` as vehicle motion
    (:func:`to_vehicle`)."""
    from pyulog import ULog  # an optional dependency: only this function needs it

    log = ULog(path, ["sensor_combined"])
    d = log.get_dataset("sensor_combined").data
    accel = np.column_stack([d[f"accelerometer_m_s2[{i}]"] for i in range(3)])
    gyro = np.column_stack([d[f"gyro_rad[{i}]"] for i in range(3)])
    return to_vehicle(d["timestamp"], accel, gyro, dt, smooth_s)


if __name__ == "__main__":
    import sys

    if len(sys.argv) != 3:
        sys.exit("usage: python -m regler.sources.ulog LOG.ulg OUT.csv")
    write_csv(read(sys.argv[1]), sys.argv[2])
    print(f"wrote {sys.argv[2]}")
