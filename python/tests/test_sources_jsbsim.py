"""Flights from JSBSim: the conversion from JSBSim's body axes and units to regler's vehicle
frame, checked by hand on a level, a climbing and a banked state, and on JSBSim's own trimmed
flights against the physics of those states; the flights cued through the washout and the
controller are felt closer to the aircraft than a still cabin."""

from __future__ import annotations

import json
import os
import math
import subprocess
import sys

import numpy as np
import pytest

import regler
from conftest import regler_binary
from regler.sources import jsbsim as js

G = js.G


def test_the_conversion_by_hand_level_climbing_and_banked():
    # Level, unaccelerated: JSBSim's n-pilot is (0, 0, -1) g (body z down): regler's (0, 0, g).
    f, w = js.to_vehicle_frame([[0.0, 0.0, -1.0]], [[0.0, 0.0, 0.0]])
    assert np.allclose(f, [[0, 0, G]]) and np.allclose(w, 0)
    # Climbing steadily at pitch θ: the specific force is gravity's opposite seen in the body,
    # (sin θ, 0, -cos θ) g in FRD: forward and up in regler's frame.
    th = math.radians(6)
    f, _ = js.to_vehicle_frame([[math.sin(th), 0.0, -math.cos(th)]], [[0, 0, 0]])
    assert np.allclose(f, [[G * math.sin(th), 0, G * math.cos(th)]])
    # A coordinated right turn banked 30° at V: no side force, g / cos 30° along body z, the
    # turn rate ψ̇ = g tan 30° / V split as q = ψ̇ sin 30°, r = ψ̇ cos 30° (FRD): in regler's
    # frame (y left, z up) the rates change sign, a right turn is a negative yaw.
    v, phi = 50.0, math.radians(30)
    psidot = G * math.tan(phi) / v
    f, w = js.to_vehicle_frame([[0, 0, -1 / math.cos(phi)]], [[0, psidot * math.sin(phi), psidot * math.cos(phi)]])
    assert np.allclose(f, [[0, 0, G / math.cos(phi)]])
    assert np.allclose(w, [[0, -psidot * math.sin(phi), -psidot * math.cos(phi)]])
    # The frames share x (forward): a right roll (p > 0 in FRD, the right wing down) is the
    # same rotation about regler's x (y left toward z up), while a side force to the right
    # (y > 0 in FRD) is negative along regler's y (left).
    f, w = js.to_vehicle_frame([[0, 0.1, -1]], [[0.2, 0, 0]])
    assert f[0, 1] == pytest.approx(-0.1 * G) and w[0, 0] == pytest.approx(0.2)


def test_jsbsim_level_flight_and_climb_feel_gravity_only():
    level = js.fly("level", 3.0)
    f = level["f"]
    assert len(level["t"]) == 751 and np.allclose(np.diff(level["t"]), 0.004)
    # Unaccelerated: |f| = g, nearly all of it up; no rotation.
    assert np.allclose(np.linalg.norm(f, axis=1), G, rtol=5e-3)
    assert np.abs(f[:, 1]).max() < 0.05 and np.abs(level["omega"]).max() < 1e-3
    climb = js.fly("climb", 3.0)["f"]
    assert np.allclose(np.linalg.norm(climb, axis=1), G, rtol=5e-3)
    # The nose above the 3° flight path (the angle of attack on top): f_x = g sin θ forward.
    pitch = np.degrees(np.arctan2(climb[:, 0], climb[:, 2]))
    assert np.all(pitch > 3.0) and np.all(pitch < 12.0)


@pytest.mark.parametrize("bank", [30, 45])
def test_jsbsim_banked_turn_has_no_side_force_and_the_turn_rate_of_its_bank(bank):
    m = js.fly(f"turn-{bank}", 3.0)
    f, w = m["f"].mean(axis=0), m["omega"].mean(axis=0)
    phi = math.radians(bank)
    assert abs(f[1]) < 0.05, f"side force {f[1]} m/s²"
    assert f[2] == pytest.approx(G / math.cos(phi), rel=0.01)
    # The turn's rate vector is vertical: its body components in the ratio of the bank.
    assert w[1] < 0 and w[2] < 0 and w[1] / w[2] == pytest.approx(math.tan(phi), rel=0.01)
    # Its magnitude g tan φ / V at the true airspeed of 100 kt calibrated at 3000 ft (JSBSim's
    # trim: 53.76 m/s).
    assert np.linalg.norm(w) == pytest.approx(G * math.tan(phi) / 53.76, rel=0.01)


def test_an_aileron_doublet_rolls_right_first_and_turbulence_is_seeded():
    m = js.fly("aileron-doublet", 6.0)
    wx = m["omega"][:, 0]
    first = np.argmax(np.abs(wx) > 0.1)
    assert first > 0 and wx[first] > 0, "the right aileron first: a right roll, positive about x forward"
    assert wx.max() > 0.3 and wx.min() < -0.1
    a, b, c = (js.fly("turbulence", 2.0, seed=s)["f"] for s in (1, 1, 2))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match="unknown flight 'loop'"):
        js.fly("loop")


@pytest.mark.parametrize("flight", ["aileron-doublet", "elevator-doublet", "take-off", "turbulence"])
def test_a_jsbsim_flight_cued_on_the_arm_is_felt_closer_than_a_still_cabin(flight, tmp_path):
    # 20 s of the flight as the vehicle CSV, cued by `regler cue` (the joint-space MPC, the
    # recorded future over its horizon), scored on the cabin's actual path.
    csv = tmp_path / f"{flight}.csv"
    js.write_csv(js.fly(flight, 20.0), str(csv))
    out = tmp_path / "cue"
    r = subprocess.run([str(regler_binary()), "cue", "--vehicle", str(csv), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "cue.json").read_text())
    assert summary["still_cabin"]["combined"] == pytest.approx(1.0, abs=1e-9)
    # Measured: 0.20, 0.78, 0.39, 0.62 (the bound: 0.08, 0.69, 0.26, 0.42).
    assert summary["score"]["combined"] < 0.85, summary["score"]["combined"]
    assert summary["limit_contact_cycles"] == 0


def test_regler_cue_flies_jsbsim_itself_and_names_what_is_wrong(tmp_path):
    env = {**os.environ, "REGLER_PYTHON": sys.executable}
    out = tmp_path / "cue"
    r = subprocess.run(
        [str(regler_binary()), "cue", "--flight", "elevator-doublet", "--flight-seconds", "8", "--out", str(out)], capture_output=True, text=True, env=env
    )
    assert r.returncode == 0, r.stderr
    assert "JSBSim c172p elevator-doublet (8.0 s)" in r.stdout
    flown = np.loadtxt(out / "flight.csv", delimiter=",", skiprows=1)
    assert flown.shape == (2001, 7) and json.loads((out / "cue.json").read_text())["score"]["combined"] < 1.0
    r = subprocess.run([str(regler_binary()), "cue", "--flight", "loop", "--out", str(tmp_path / "x")], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "--flight loop: " in r.stderr and "turn-30" in r.stderr, r.stderr
    r = subprocess.run(
        [str(regler_binary()), "cue", "--flight", "level", "--out", str(tmp_path / "y")],
        capture_output=True,
        text=True,
        env={**env, "REGLER_PYTHON": str(tmp_path / "no-python")},
    )
    assert r.returncode == 2 and "set REGLER_PYTHON" in r.stderr, r.stderr


def test_a_jsbsim_flight_end_to_end_through_the_daemon_and_the_robot_stand_in(tmp_path):
    # 20 s of JSBSim, cued by `regler cue` (the joint-space MPC), the cabin's cue played to
    # `regler demo`: the RSI daemon and the robot emulator over loopback in real time.
    flight = js.fly("aileron-doublet", 20.0)
    js.write_csv(flight, str(tmp_path / "flight.csv"))
    r = subprocess.run([str(regler_binary()), "cue", "--vehicle", str(tmp_path / "flight.csv"), "--out", str(tmp_path / "cue")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cue = np.genfromtxt(tmp_path / "cue" / "cabin.csv", delimiter=",", names=True, dtype=None, encoding=None)
    cols = ["t_s", "desired_x_m", "desired_y_m", "desired_z_m", "desired_r_deg", "desired_p_deg", "desired_h_deg"]
    np.savetxt(tmp_path / "cue.csv", np.column_stack([cue[c] for c in cols]), delimiter=",", header="t_s,x_m,y_m,z_m,r_deg,p_deg,h_deg", comments="", fmt="%.7f")
    demo = tmp_path / "demo"
    r = subprocess.run(
        [str(regler_binary()), "demo", "--trajectory", str(tmp_path / "cue.csv"), "--duration", "20", "--task", "6d", "--out", str(demo)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    emu = np.genfromtxt(demo / "emulator.csv", delimiter=",", names=True)
    daemon = np.genfromtxt(demo / "daemon.csv", delimiter=",", names=True, dtype=None, encoding=None)
    m = regler.Model.kr500()
    # Every set-point the robot received inside the ranges, away from them, and within the
    # velocity and acceleration limits (by differences of the logged degrees: 1e-5° rounding).
    q = np.radians(np.column_stack([emu[f"set{i}_deg"] for i in range(1, 7)]))
    margin = np.minimum(q - m.ranges[:, 0], m.ranges[:, 1] - q)
    assert margin.min() > np.radians(1.0), f"a set-point within {np.degrees(margin.min()):.2f}° of a range"
    rounding = np.radians(2e-5)
    assert np.all(np.abs(np.diff(q, axis=0)) / 0.004 <= m.max_velocity * (1 + 1e-6) + rounding / 0.004)
    # A missed reply is the robot's own hold (HOLDON), not a set-point of the daemon's: across n
    # held cycles the velocity may change by n + 1 cycles of the acceleration limit, the rule of
    # EmulatorReport::limit_check (crates/regler-rsi/src/emulator.rs). Every other cycle within
    # the limit itself.
    a_max = m.max_acceleration * (1 + 1e-6) + 2 * rounding / 0.004**2
    v_prev, prev, held = np.zeros(6), q[0], 0
    for k, (qk, missed) in enumerate(zip(q[1:], emu["missed"][1:].astype(bool)), start=1):
        if missed:
            prev, held = qk, held + 1
            continue
        v = (qk - prev) / 0.004
        a = np.abs(v - v_prev) / 0.004 / (held + 1)
        assert np.all(a <= a_max), f"cycle {k}: {np.degrees(a)} °/s² after {held} held"
        v_prev, prev, held = v, qk, 0
    # The cabin's actual pose at each cycle of the session clock (the daemon's t_s).
    running = {int(i): t for i, t, s in zip(daemon["ipoc"], daemon["t_s"], daemon["state"]) if s == "running"}
    rows = [(running[int(i)], k) for k, i in enumerate(emu["ipoc"]) if int(i) in running]
    k = np.round(np.array([t for t, _ in rows]) / 0.004).astype(int)
    pose = np.column_stack([emu[c] for c in ["x_m", "y_m", "z_m", "r_rad", "p_rad", "h_rad"]])[[j for _, j in rows]]
    keep = k < len(flight["t"])
    k, pose = k[keep], pose[keep]
    assert len(k) > 0.95 * len(flight["t"]) and np.all(np.diff(k) == 1)
    cue_xyz = np.column_stack([cue[c] for c in cols[1:4]])[k]
    after = k * 0.004 >= 1.0
    err = np.linalg.norm(pose[after, :3] - cue_xyz[after], axis=1)
    assert err.max() < 0.010, f"the cabin {err.max() * 1e3:.1f} mm off its cue"
    # What the robot stand-in did, felt against the aircraft: below a still cabin (measured 0.22;
    # the cue offline 0.20).
    acc = flight["f"] - [0.0, 0.0, js.G]
    felt = regler.cue_score(acc[k], flight["omega"][k], pose, 0.004)["combined"]
    still = regler.cue_score(acc[k], flight["omega"][k], np.repeat(pose[:1], len(k), axis=0), 0.004)["combined"]
    assert still == pytest.approx(1.0, abs=1e-9) and felt < 0.5, felt
