"""A road drive recorded by a phone (the CSV of the iOS app SensorLog, as in
cloudpose/smartphone_driving_dataset) as vehicle motion.

A phone in a holder has its own axes, not the car's. The converter finds the car's axes in
the recording itself:

* **up** is against the mean of Core Motion's gravity estimate (``motionGravityX/Y/Z``, in G,
  pointing down in the device frame), or, without it, along the mean specific force;
* **forward** is the heading about up that best takes what the car's horizontal specific
  force must be, dv/dt forward and v·ω left (the centripetal force of a turn), from the GPS
  speed (``locationSpeed``, m/s; negative where invalid) and the yaw rate, to what the phone
  measured: a least-squares rotation (2-D Procrustes), all smoothed over 2 s. The fit's gain
  (1.0: measured and expected force agree in size) is reported;
* **left** = up × forward.

The specific force is ``−accelerometerAcceleration · g`` (Core Motion reports acceleration
in G with gravity included and of gravity's sign: a phone standing on its bottom edge reads
y = −1; checked against ``motionGravity`` on every file, refused if they disagree) and the
angular velocity Core Motion's bias-corrected ``motionRotationRate`` (rad/s, right-handed
about the device axes), else the raw ``gyroRotation``. Both are rotated into the vehicle frame
(FLU), resampled and smoothed (:func:`regler.sources.resample.to_grid`).

Errors name the file, the line and the column.
"""

from __future__ import annotations

import csv
from typing import Dict, List, Optional, Sequence

import numpy as np

from regler.sources.resample import to_grid, write_csv  # noqa: F401 (re-exported)

G = 9.80665  # standard gravity (m/s²), the unit of Core Motion's accelerations

TIME = "accelerometerTimestamp_sinceReboot(s)"
ACCEL = [f"accelerometerAcceleration{a}(G)" for a in "XYZ"]
GRAVITY = [f"motionGravity{a}(G)" for a in "XYZ"]
RATE = [f"motionRotationRate{a}(rad/s)" for a in "XYZ"]
GYRO = [f"gyroRotation{a}(rad/s)" for a in "XYZ"]
SPEED = "locationSpeed(m/s)"


class SensorLogError(ValueError):
    """A SensorLog file that cannot be read as a drive: the file, line and column named."""


def _columns(header: List[str], names: Sequence[str]) -> Optional[List[int]]:
    if all(n in header for n in names):
        return [header.index(n) for n in names]
    return None


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - np.outer(v @ up, up)


def mounting(t: np.ndarray, f_dev: np.ndarray, w_dev: np.ndarray, up: np.ndarray, speed_t: np.ndarray, speed: np.ndarray, smooth_s: float = 2.0):
    """The phone's mounting: the rotation ``R`` (rows forward, left, up in device axes) that
    takes device vectors to the vehicle frame, and the gain of the fit (see the module's
    text). ``f_dev`` (N, 3) specific force and ``w_dev`` angular velocity in device axes at
    times ``t``; ``speed`` the GPS ground speed at ``speed_t`` (valid samples only)."""
    up = up / np.linalg.norm(up)
    if len(speed_t) < 10 or speed_t[-1] - speed_t[0] < 10.0:
        raise SensorLogError("fewer than 10 s of valid GPS speed: the forward direction cannot be found (give forward=)")
    step = 0.1
    grid = np.arange(max(t[0], speed_t[0]), min(t[-1], speed_t[-1]), step)
    width = max(1, int(round(smooth_s / step)))
    kernel = np.ones(width) / width

    def smooth(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, kernel, mode="same")

    v = smooth(np.interp(grid, speed_t, speed))
    yaw = smooth(np.interp(grid, t, w_dev @ up))
    # What the car's horizontal specific force must be: dv/dt forward, v·ω (centripetal) left.
    want = np.column_stack([np.gradient(v, step), v * yaw])
    # The horizontal plane's axes in the device, and the measured force in them.
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    fh = np.column_stack([smooth(np.interp(grid, t, f_dev @ e)) for e in (e1, e2)])
    keep = slice(width, len(grid) - width)  # away from the smoothing's edges
    want, fh = want[keep], fh[keep]
    if not np.any(np.linalg.norm(want, axis=1) > 0.3):
        raise SensorLogError("the car never accelerates, brakes or turns at 0.3 m/s²: the forward direction cannot be found (give forward=)")
    # The rotation about up that best takes what it must be to what was measured (2-D Procrustes).
    M = fh.T @ want
    psi = np.arctan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    fwd = np.cos(psi) * e1 + np.sin(psi) * e2
    left = np.cross(up, fwd)
    R = np.vstack([fwd, left, up])
    fit = fh @ np.array([[np.cos(psi), np.sin(psi)], [-np.sin(psi), np.cos(psi)]]).T  # in (forward, left)
    gain = float(np.sum(fit * want) / np.sum(want * want))
    return R, gain


def read(path: str, dt: float = 0.004, smooth_s: float = 0.2, forward: Optional[Sequence[float]] = None) -> Dict[str, np.ndarray]:
    """The SensorLog CSV ``path`` as vehicle motion (``t``, ``f``, ``omega`` every ``dt`` s;
    ``R`` the mounting and ``gain`` its forward fit, None where ``forward`` was given: the
    phone's forward direction in device axes, e.g. ``(0, 0, -1)`` for a phone whose back
    camera looks ahead)."""
    try:
        fh = open(path, newline="", encoding="utf-8-sig")
    except OSError as e:
        raise SensorLogError(f"{path}: {e.strerror}") from None
    with fh:
        rows = csv.reader(fh)
        header = next(rows, None)
        if header is None:
            raise SensorLogError(f"{path}: empty file")
        header = [h.strip() for h in header]
        need = [TIME] + ACCEL
        missing = [n for n in need if n not in header]
        if missing:
            raise SensorLogError(f"{path}, line 1: no column {', '.join(repr(m) for m in missing)} (a SensorLog CSV with the accelerometer logged)")
        cols = {"t": [header.index(TIME)], "a": [header.index(n) for n in ACCEL]}
        for key, names in (("g", GRAVITY), ("w", RATE)):
            c = _columns(header, names)
            if c is not None:
                cols[key] = c
        if "w" not in cols:
            c = _columns(header, GYRO)
            if c is None:
                raise SensorLogError(f"{path}, line 1: no angular velocity (neither motionRotationRate nor gyroRotation columns)")
            cols["w"] = c
        speed_col = header.index(SPEED) if SPEED in header else None
        data: Dict[str, List[List[float]]] = {k: [] for k in cols}
        speed: List[float] = []
        lines: List[int] = []  # the file's line of each sample (blank lines skipped)
        for line, row in enumerate(rows, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            lines.append(line)
            for key, idx in cols.items():
                vals = []
                for i in idx:
                    cell = row[i].strip() if i < len(row) else ""
                    try:
                        x = float(cell)
                    except ValueError:
                        raise SensorLogError(f"{path}, line {line}, column {header[i]!r}: {cell!r} is not a number") from None
                    if not np.isfinite(x):
                        raise SensorLogError(f"{path}, line {line}, column {header[i]!r}: {cell!r} is not finite")
                    vals.append(x)
                data[key].append(vals)
            if speed_col is not None:
                try:
                    speed.append(float(row[speed_col]))
                except (ValueError, IndexError):
                    speed.append(-1.0)
    if len(data["t"]) < 2:
        raise SensorLogError(f"{path}: fewer than two samples")
    t = np.array(data["t"])[:, 0]
    back = np.nonzero(np.diff(t) <= 0)[0]
    if len(back):
        k = back[0] + 1
        raise SensorLogError(f"{path}, line {lines[k]}, column {TIME!r}: the time does not increase ({t[k]} after {t[k - 1]})")
    f_dev = -np.array(data["a"]) * G
    w_dev = np.array(data["w"])
    if "g" in data:
        down = np.array(data["g"]).mean(axis=0)
        if np.dot(down, -f_dev.mean(axis=0)) < 0.9 * np.linalg.norm(down) * np.linalg.norm(f_dev.mean(axis=0)):
            raise SensorLogError(
                f"{path}: the accelerometer's mean and Core Motion's gravity disagree by more than 25° (not the sign convention of SensorLog on iOS)"
            )
        up = -down
    else:
        up = f_dev.mean(axis=0)
    up = up / np.linalg.norm(up)
    if forward is None:
        s = np.array(speed) if speed else np.zeros(0)
        valid = s >= 0
        try:
            R, gain = mounting(t, f_dev, w_dev, up, t[valid], s[valid])
        except SensorLogError as e:
            raise SensorLogError(f"{path}: {e}") from None
    else:
        fwd = _horizontal(np.asarray(forward, dtype=float)[None, :], up)[0]
        if np.linalg.norm(fwd) < 0.5:
            raise SensorLogError(f"{path}: forward {tuple(forward)} is not horizontal in this recording (up is {tuple(np.round(up, 3))} in device axes)")
        fwd /= np.linalg.norm(fwd)
        R, gain = np.vstack([fwd, np.cross(up, fwd), up]), None
    m = to_grid(t, f_dev @ R.T, w_dev @ R.T, dt, smooth_s)
    m["R"], m["gain"] = R, gain
    return m


if __name__ == "__main__":
    import sys

    if len(sys.argv) != 3:
        sys.exit("usage: python -m regler.sources.sensorlog DRIVE.csv OUT.csv")
    try:
        m = read(sys.argv[1])
    except SensorLogError as e:
        sys.exit(f"error: {e}")
    write_csv(m, sys.argv[2])
    gain = "" if m["gain"] is None else f"; forward fit gain {m['gain']:.2f}"
    print(f"wrote {sys.argv[2]}: {m['t'][-1]:.1f} s{gain}; vehicle axes in the phone's: forward {np.round(m['R'][0], 3)}, up {np.round(m['R'][2], 3)}")
