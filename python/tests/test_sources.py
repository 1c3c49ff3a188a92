"""Vehicle motion from real sources: the ULog conversion (FRD → FLU, resampling, smoothing)."""

from __future__ import annotations

import numpy as np
import pytest

from regler.sources import ulog


def test_an_imu_in_frd_becomes_vehicle_motion_in_flu():
    # 2 s at an irregular ~250 Hz: at rest, then 2 m/s² forward and a right turn at 0.3 rad/s.
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(3000, 5000, 500)).astype(float)
    moving = (t - t[0]) > 1e6
    accel = np.column_stack([np.where(moving, 2.0, 0.0), np.zeros(500), np.full(500, -9.81)])
    gyro = np.column_stack([np.zeros(500), np.zeros(500), np.where(moving, 0.3, 0.0)])
    m = ulog.to_vehicle(t, accel, gyro, dt=0.004, smooth_s=0.0)
    assert np.allclose(np.diff(m["t"]), 0.004) and m["t"][0] == 0.0
    # At rest: gravity up in FLU; moving: forward force, and a right turn is a negative yaw rate.
    assert np.allclose(m["f"][10], [0.0, 0.0, 9.81]) and np.allclose(m["omega"][10], 0.0)
    assert np.allclose(m["f"][-5], [2.0, 0.0, 9.81]) and np.isclose(m["omega"][-5][2], -0.3)
    # Smoothing keeps a constant signal and its ends.
    s = ulog.to_vehicle(t, accel, gyro, dt=0.004, smooth_s=0.1)
    assert np.allclose(s["f"][0], [0.0, 0.0, 9.81]) and np.allclose(s["f"][-1], [2.0, 0.0, 9.81])
    with pytest.raises(ValueError, match="strictly increasing"):
        ulog.to_vehicle(t[::-1], accel, gyro)


def test_the_csv_has_the_columns_regler_cue_reads(tmp_path):
    t = np.arange(0, 1e6, 4000.0)
    m = ulog.to_vehicle(t, np.tile([0.5, 0.0, -9.81], (len(t), 1)), np.zeros((len(t), 3)), smooth_s=0.0)
    p = tmp_path / "v.csv"
    ulog.write_csv(m, str(p))
    lines = p.read_text().splitlines()
    assert lines[0] == "t_s,fx_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s"
    assert lines[2] == "0.004000,0.500000,0.000000,9.810000,0.000000,0.000000,0.000000"


# --- a phone's road drive (SensorLog CSV) ---

from regler.sources import sensorlog  # noqa: E402

HEAD = [
    "loggingTime(txt)",
    "locationSpeed(m/s)",
    "accelerometerTimestamp_sinceReboot(s)",
    *sensorlog.ACCEL,
    *sensorlog.RATE,
    *sensorlog.GRAVITY,
]


def _phone_mount(yaw_deg: float) -> np.ndarray:
    """Rows forward, left, up of the car in the axes of a phone standing on its side (its x
    down), back camera ahead but turned ``yaw_deg`` about the vertical."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    up = np.array([-1.0, 0.0, 0.0])
    fwd = np.array([0.0, -s, -c])
    return np.vstack([fwd, np.cross(up, fwd), up])


def _drive(path, R: np.ndarray, rows=None) -> None:
    """30 s at 10 Hz, written by hand from the car's motion: 10 m/s, 2 m/s² from 5 to 8 s, a
    left turn at 0.3 rad/s from 14 to 20 s; what the phone reads is R's transpose of it, with
    Core Motion's signs (acceleration in G of gravity's sign, gravity pointing down)."""
    t = np.arange(0.0, 30.0, 0.1)
    acc = np.where((t >= 5) & (t < 8), 2.0, 0.0)
    v = 10.0 + np.concatenate([[0.0], np.cumsum(acc[:-1]) * 0.1])
    yaw = np.where((t >= 14) & (t < 20), 0.3, 0.0)
    f = np.column_stack([acc, v * yaw, np.full_like(t, sensorlog.G)])
    w = np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw])
    a_dev = -(f @ R) / sensorlog.G
    w_dev = w @ R
    g_dev = np.tile(np.array([0.0, 0.0, -1.0]) @ R, (len(t), 1))
    lines = [",".join(HEAD)]
    for k in range(len(t)):
        cells = [f"2018-04-08 10:31:{k / 10:.3f}", f"{v[k]}", f"{1000.0 + t[k]}", *map(str, a_dev[k]), *map(str, w_dev[k]), *map(str, g_dev[k])]
        lines.append(",".join(cells))
    for i, row in (rows or {}).items():
        lines[i] = row(lines[i])
    path.write_text("\n".join(lines) + "\n")


def test_a_phone_drive_is_turned_into_the_cars_axes(tmp_path):
    R = _phone_mount(20.0)
    p = tmp_path / "drive.csv"
    _drive(p, R)
    m = sensorlog.read(str(p), dt=0.01, smooth_s=0.0)
    # The mounting, found from the recording alone, is the one the file was written with.
    assert np.allclose(m["R"], R, atol=1e-3), m["R"]
    assert 0.9 < m["gain"] < 1.1
    t, f, w = m["t"], m["f"], m["omega"]
    at = lambda s: int(round(s / 0.01))  # noqa: E731
    assert np.allclose(f[at(2.0)], [0.0, 0.0, sensorlog.G], atol=1e-3)
    assert np.allclose(f[at(6.5)], [2.0, 0.0, sensorlog.G], atol=1e-3)
    # In the turn: 16 m/s after the acceleration, 0.3 rad/s to the left, 4.8 m/s² to the left.
    assert np.allclose(f[at(17.0)], [0.0, 4.8, sensorlog.G], atol=1e-3)
    assert np.allclose(w[at(17.0)], [0.0, 0.0, 0.3], atol=1e-6)
    assert np.isclose(t[-1], 29.9)
    # Told where forward is, the same axes.
    told = sensorlog.read(str(p), dt=0.01, smooth_s=0.0, forward=R[0])
    assert np.allclose(told["R"], R, atol=1e-9) and told["gain"] is None


def test_a_bad_phone_drive_is_refused_with_its_line_and_column(tmp_path):
    R = _phone_mount(0.0)
    p = tmp_path / "drive.csv"
    _drive(p, R, rows={0: lambda h: h.replace("accelerometerAccelerationY(G)", "accY")})
    with pytest.raises(sensorlog.SensorLogError, match=r"line 1: no column 'accelerometerAccelerationY\(G\)'"):
        sensorlog.read(str(p))
    # A cell that is no number: file, line, column.
    _drive(p, R, rows={42: lambda r: r.replace(r.split(",")[4], "n/a", 1)})
    with pytest.raises(sensorlog.SensorLogError, match=r"drive.csv, line 43, column 'accelerometerAccelerationY\(G\)': 'n/a' is not a number"):
        sensorlog.read(str(p))
    # Time that steps back.
    _drive(p, R, rows={100: lambda r: ",".join(c if i != 2 else "999.0" for i, c in enumerate(r.split(",")))})
    with pytest.raises(sensorlog.SensorLogError, match=r"line 101, column 'accelerometerTimestamp_sinceReboot\(s\)': the time does not increase"):
        sensorlog.read(str(p))
    # Behind a blank line, still the file's own line.
    _drive(p, R, rows={50: lambda r: "\n" + r, 100: lambda r: ",".join(c if i != 2 else "999.0" for i, c in enumerate(r.split(",")))})
    with pytest.raises(sensorlog.SensorLogError, match=r"line 102, column 'accelerometerTimestamp_sinceReboot\(s\)': the time does not increase"):
        sensorlog.read(str(p))
    # Told a forward that is vertical: the file named.
    _drive(p, R)
    with pytest.raises(sensorlog.SensorLogError, match=r"drive.csv: forward \(1.0, 0.0, 0.0\) is not horizontal"):
        sensorlog.read(str(p), forward=(1.0, 0.0, 0.0))
    # An accelerometer of the other sign (an Android export relabelled) disagrees with gravity.
    q = tmp_path / "flipped.csv"
    _drive(q, R)
    lines = q.read_text().splitlines()
    flipped = [lines[0]] + [",".join(c if i not in (3, 4, 5) else str(-float(c)) for i, c in enumerate(r.split(","))) for r in lines[1:]]
    q.write_text("\n".join(flipped) + "\n")
    with pytest.raises(sensorlog.SensorLogError, match="gravity disagree"):
        sensorlog.read(str(q))
    with pytest.raises(sensorlog.SensorLogError, match="none.csv: No such file"):
        sensorlog.read(str(tmp_path / "none.csv"))
