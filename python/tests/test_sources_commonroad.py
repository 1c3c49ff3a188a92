"""Drives from commonroad-vehicle-models' multi-body model: the conventions (SAE axes to
regler's frame) checked against the physics of the drives — the turn's centripetal force and
rate, the heading the rates integrate to, a body that rolls out of the turn and dives under
the brake — and a drive cued by `regler cue --drive` felt closer than a still cabin."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import regler_binary
from regler.sources import commonroad as cr

G = cr.G


@pytest.fixture(scope="module")
def turn():
    return cr.drive("turn-90", 9.0)


def test_straight_driving_feels_gravity_only_and_the_model_does_not_weave():
    # The first 2 s of the braking drive: 100 km/h straight on, settled on the suspension.
    m = cr.drive("braking", 1.9)
    f, w = m["f"], m["omega"]
    assert np.allclose(f[:, 2], G, atol=0.01) and np.abs(f[:, :2]).max() < 0.03
    # The tyres' camber sign made smooth (their published one makes the car weave by
    # ±0.3 m/s² sideways at this speed).
    assert np.abs(w).max() < 1e-3 and np.abs(m["y"]).max() < 0.01


def test_a_right_turn_pulls_toward_its_centre_at_v2_over_r_and_turns_the_heading_90_degrees(turn):
    f, w, t = turn["f"], turn["omega"], turn["t"]
    speed = turn["speed"]
    # On the arc (25 m of straight at 20 km/h take 4.5 s; the arc of 12 m radius 3.4 s): the
    # centripetal force points right (regler's y is left: negative), about v²/R; the yaw rate
    # is clockwise (negative about z up), about v/R.
    mid = (t > 5.6) & (t < 7.2)
    v, radius = float(np.mean(speed)), 12.0
    assert np.mean(f[mid, 1]) == pytest.approx(-(v**2) / radius, rel=0.2)
    assert np.mean(w[mid, 2]) == pytest.approx(-v / radius, rel=0.1)
    # The rates integrate to the road's heading: a quarter turn to the right.
    assert np.sum(w[:, 2]) * 0.004 == pytest.approx(-math.pi / 2, rel=0.02)
    assert turn["x"][-1] == pytest.approx(37.0, abs=0.3) and turn["y"][-1] > 12.0  # out of the arc
    # The body rolls out of the turn (SAE roll negative: the left side down), by a car's
    # 0.3-1.5° per m/s² of lateral acceleration.
    roll = np.degrees(turn["roll"][::4][: len(t)])
    assert np.mean(roll[mid]) < 0
    gradient = np.mean(roll[mid]) / np.mean(f[mid, 1])
    assert 0.3 < gradient < 1.5, gradient


def test_braking_pulls_forward_less_and_dives_the_nose():
    m = cr.drive("braking", 6.0)
    f, w, t = m["f"], m["omega"], m["t"]
    hard = (t > 3.0) & (t < 5.0)
    # The specific force points backward under the brake (−8 m/s², the pitched body adding
    # a little gravity along its x); 100 km/h falls to the crawl by 5.7 s.
    assert np.mean(f[hard, 0]) == pytest.approx(-8.0, abs=0.6)
    assert m["speed"][0] == pytest.approx(100 / 3.6, rel=1e-3) and m["speed"][-1] < 0.5
    # The nose dives (SAE pitch negative) by a car's 1-5°, at a nose-down rate first: positive
    # about regler's y (left); when the brake lets go it comes back up (negative).
    pitch = np.degrees(m["pitch"])
    assert -5.0 < pitch.min() < -1.0
    onset = (t > 2.0) & (t < 2.3)
    release = (t > 5.6) & (t < 5.9)
    assert w[onset, 1].max() > 0.05 and w[release, 1].min() < -0.05
    # Straight on: no yaw, little roll.
    assert np.abs(w[:, 2]).max() < 0.02 and np.abs(m["y"]).max() < 0.05


def test_a_lane_change_to_the_left_pushes_left_first_and_ends_straight():
    m = cr.drive("lane-change", 7.0)
    f, w = m["f"], m["omega"]
    assert m["y"][-1] == pytest.approx(-3.5, abs=0.1)  # SAE y is right: 3.5 m to the left
    assert np.argmax(f[:, 1]) < np.argmin(f[:, 1]) and f[:, 1].max() > 1.5
    assert abs(np.sum(w[:, 2]) * 0.004) < 0.01  # heading back along the road


def test_unknown_drives_and_lengths_are_refused():
    with pytest.raises(ValueError, match="unknown drive 'drift'.*lane-change"):
        cr.drive("drift")
    with pytest.raises(ValueError, match="seconds"):
        cr.drive("slalom", -1.0)


def test_regler_cue_drives_the_vehicle_model_itself_and_its_bound_is_what_the_arm_follows(tmp_path):
    # The braking drive (8 m/s² from 100 km/h): more than the tilt can give, so the bound works
    # at its limits throughout. The cue is felt closer to the car than a still cabin, and the
    # bound's path is one the controller's last line follows (no range contact), felt at least
    # as close to the car as the joint-space MPC it starts from.
    env = {**os.environ, "REGLER_PYTHON": sys.executable}
    out = tmp_path / "cue"
    r = subprocess.run(
        [str(regler_binary()), "cue", "--drive", "braking", "--drive-seconds", "8", "--bound", "--out", str(out)], capture_output=True, text=True, env=env
    )
    assert r.returncode == 0, r.stderr
    assert "commonroad MB (BMW 320i) braking (8.0 s)" in r.stdout, r.stdout
    driven = np.loadtxt(out / "drive.csv", delimiter=",", skiprows=1)
    assert driven.shape == (2001, 7)
    summary = json.loads((out / "cue.json").read_text())
    assert summary["limit_contact_cycles"] == 0
    assert summary["score"]["combined"] < 0.85, summary["score"]["combined"]
    line = next(x for x in r.stdout.splitlines() if x.startswith("regler cue: the bound:"))
    assert line.endswith("; 0 limit-contact cycles"), line
    assert summary["bound"]["combined"] <= summary["score"]["combined"], (summary["bound"]["combined"], summary["score"]["combined"])
    assert summary["bound"]["combined"] < 0.45, line
    r = subprocess.run([str(regler_binary()), "cue", "--drive", "drift", "--out", str(tmp_path / "x")], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "--drive drift: " in r.stderr and "lane-change" in r.stderr, r.stderr
    r = subprocess.run(
        [str(regler_binary()), "cue", "--drive", "slalom", "--flight", "level", "--out", str(tmp_path / "y")], capture_output=True, text=True, env=env
    )
    assert r.returncode != 0 and "cannot be used with" in r.stderr, r.stderr
