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
