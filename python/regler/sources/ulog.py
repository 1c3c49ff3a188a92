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

from regler.sources.resample import FRD_TO_FLU, HEADER, to_grid, write_csv  # noqa: F401 (re-exported)


def to_vehicle(t_us: np.ndarray, accel_frd: np.ndarray, gyro_frd: np.ndarray, dt: float = 0.004, smooth_s: float = 0.1) -> Dict[str, np.ndarray]:
    """Samples of an IMU in FRD (``t_us``: time stamps in µs, any spacing; ``accel_frd``
    (N, 3): specific force in m/s², (0, 0, −9.81) at rest; ``gyro_frd`` (N, 3): rad/s) as
    vehicle motion in FLU every ``dt`` s from the first sample: ``t``, ``f`` (specific force,
    (0, 0, +9.81) at rest) and ``omega``, smoothed over ``smooth_s`` s
    (:func:`regler.sources.resample.to_grid`)."""
    t = np.asarray(t_us, dtype=float) * 1e-6
    return to_grid(t, np.asarray(accel_frd, dtype=float) * FRD_TO_FLU, np.asarray(gyro_frd, dtype=float) * FRD_TO_FLU, dt, smooth_s)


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
