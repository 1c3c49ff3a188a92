"""Drives from a vehicle-dynamics model: the multi-body model (MB) of commonroad-vehicle-models
(PyPI ``commonroad-vehicle-models``, TUM's CommonRoad; the BMW 320i of its
``parameters_vehicle2``) driven by a driver model through a named manoeuvre — a lane change,
a slalom, braking from 100 km/h to a stop, a 90° turn — so that the body's roll and pitch on
its suspension, the tyres' slip and the wheels' spin are in the vehicle motion, as in a
driving simulator.

The driver: pure pursuit of the manoeuvre's path (look-ahead 0.8 s of travel, at least 6 m),
its steering angle reached at the model's steering rate limit; the speed held by a
proportional throttle and brake, or the brake schedule of the manoeuvre.

Conventions (checked by the tests): the MB model's axes are SAE's (x forward, y right, z down;
positive steering and yaw rate turn right, positive roll lowers the right side, positive pitch
raises the nose). The specific force is that of the sprung body's centre of mass, in the
body's own axes (rolled and pitched on its suspension), gravity included; the angular
velocity is the body's; both turned into regler's vehicle frame (x forward, y left, z up).

``python -m regler.sources.commonroad NAME OUT.csv [SECONDS]`` writes the vehicle CSV
``regler cue --vehicle`` reads (``regler cue --drive NAME`` calls it).
"""

from __future__ import annotations

import math
from typing import Callable, Dict, Tuple

import numpy as np

from regler.sources.resample import FRD_TO_FLU, command_line, length, to_grid

G = 9.81
"""The MB model's g (m/s²)."""

KMH = 1.0 / 3.6


def _path_lane_change(speed: float) -> Callable[[np.ndarray], np.ndarray]:
    """y(x) (SAE, right positive) of a lane change 3.5 m to the left over 2.5 s of travel,
    30 m after the start."""
    x0, length = 30.0, 2.5 * speed

    def y(x: np.ndarray) -> np.ndarray:
        s = np.clip((x - x0) / length, 0.0, 1.0)
        return -3.5 * 0.5 * (1.0 - np.cos(np.pi * s))

    return y


def _path_slalom(speed: float) -> Callable[[np.ndarray], np.ndarray]:
    """y(x) of a slalom through cones 18 m apart (0.6 m to each side), from 25 m on."""
    x0, gap, side = 25.0, 18.0, 0.6

    def y(x: np.ndarray) -> np.ndarray:
        s = np.clip(x - x0, 0.0, None)
        # A quarter period to get in, then a sine through the cones.
        ramp = np.clip(s / gap, 0.0, 1.0)
        return side * ramp * np.sin(np.pi * s / gap)

    return y


def _turn_90(radius: float) -> Tuple[np.ndarray, np.ndarray]:
    """Points (x, y) every 0.25 m of a road 25 m straight, a 90° turn right of `radius`, then
    straight on."""
    straight = np.arange(0.0, 25.0, 0.25)
    arc = np.arange(0.0, 0.5 * np.pi * radius, 0.25) / radius
    after = np.arange(0.25, 200.0, 0.25)
    x = np.concatenate([straight, 25.0 + radius * np.sin(arc), np.full(len(after), 25.0 + radius)])
    y = np.concatenate([np.zeros(len(straight)), radius * (1.0 - np.cos(arc)), radius + after])
    return x, y


# Each drive: speed (m/s), default seconds, path points (x, y) SAE, brake schedule (t -> m/s²
# or None: hold the speed), what.
Brake = Callable[[float, float], "float | None"]


def _straight() -> Tuple[np.ndarray, np.ndarray]:
    x = np.arange(0.0, 400.0, 0.25)
    return x, np.zeros_like(x)


def _along(y: Callable[[np.ndarray], np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    x = np.arange(0.0, 400.0, 0.25)
    return x, y(x)


def _braking(t: float, v: float) -> "float | None":
    """Hold 100 km/h for 2 s, then brake at 8 m/s² down to a crawl of 0.3 m/s (1 km/h) and
    let go: the deceleration ends at once, as at a stop. (The model turns kinematic below
    0.1 m/s, a switch an adaptive step cannot cross smoothly: it stops there.)"""
    if t < 2.0:
        return None
    return -8.0 if v > 0.3 else 0.0


DRIVES: Dict[str, Tuple[float, float, Callable[[], Tuple[np.ndarray, np.ndarray]], "Brake | None", str]] = {
    "lane-change": (80 * KMH, 8.0, lambda: _along(_path_lane_change(80 * KMH)), None, "a lane change 3.5 m to the left in 2.5 s at 80 km/h"),
    "slalom": (50 * KMH, 12.0, lambda: _along(_path_slalom(50 * KMH)), None, "a slalom through cones 18 m apart at 50 km/h"),
    "braking": (100 * KMH, 8.0, _straight, _braking, "braking at 8 m/s² from 100 km/h (at 2 s) to a crawl of 1 km/h"),
    "turn-90": (20 * KMH, 10.0, lambda: _turn_90(12.0), None, "a 90° right turn of 12 m radius at 20 km/h"),
}
"""The named drives: speed (m/s), default length (s), path, brake schedule, what."""


CAMBER_SIGN_RAD = 0.01
"""The model's tyres shift their lateral force by sign(camber) × (a constant + a camber
term): a jump of 2 × 3.7 % of the tyre's load where the camber crosses zero, as it does
all the time when driving straight, which makes the car weave by itself (±0.3 m/s² sideways
at 100 km/h within a second, never dying out). The sign is taken smooth instead,
γ/√(γ² + ε²) with ε = this (0.57°): the weave is gone (±0.002 m/s² after 8 s); with
ε = 0.001 rad it remains."""


def _smooth_sign(x: float) -> float:
    return x / math.sqrt(x * x + CAMBER_SIGN_RAD * CAMBER_SIGN_RAD)


def vehicle():
    """The BMW 320i's parameters and the MB model's right-hand side f(x, u, p) (its tyres'
    camber sign made smooth: :data:`CAMBER_SIGN_RAD`)."""
    import vehiclemodels.utils.tire_model as tire_model
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    tire_model.sign = _smooth_sign
    return parameters_vehicle2(), vehicle_dynamics_mb


SETTLE_S = 4.0
"""The model's own initial state is not at rest on its suspension (it heaves by ±1 m/s² in
its first second, and rolls and drifts sideways for seconds): the driver drives it straight
this long before a drive's first sample."""


def initial_state(speed: float, p) -> np.ndarray:
    """The MB model's initial state rolling straight at `speed` (m/s), at the origin heading
    along x (not yet settled: :data:`SETTLE_S`)."""
    from vehiclemodels.init_mb import init_mb

    return np.array(init_mb([0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0], p), dtype=float)


# Dormand–Prince 5(4): the wheels' spin is stiff at low speed, so the step adapts.
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_E = _B - np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])


def _advance(rhs: Callable[[np.ndarray], np.ndarray], x: np.ndarray, span: float, h: float, tol: float = 1e-7) -> Tuple[np.ndarray, float]:
    """`x` integrated over `span` s by adaptive steps (the first `h`); the state and the next step."""
    done, steps = 0.0, 0
    while done < span - 1e-15:
        steps += 1
        if steps > 100_000:
            raise RuntimeError(f"the vehicle model needs steps below {h:.1e} s here (a switch or a stiffness it cannot cross)")
        h = min(h, span - done)
        k = [rhs(x)]
        for a in _A[1:]:
            k.append(rhs(x + h * sum(ai * ki for ai, ki in zip(a, k))))
        x_new = x + h * sum(b * ki for b, ki in zip(_B, k) if b != 0.0)
        err = np.max(np.abs(h * sum(e * ki for e, ki in zip(_E, k) if e != 0.0)) / (1e-3 + np.abs(x_new)))
        if err <= tol or h < 1e-7:
            x, done = x_new, done + h
            # Negative wheel spin is forbidden (as the model's own right-hand side does).
            x[23:27] = np.maximum(x[23:27], 0.0)
        h *= min(4.0, max(0.2, 0.9 * (tol / max(err, 1e-16)) ** 0.2))
    return x, h


def body_motion(x: np.ndarray, dx: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The sprung body's specific force (m/s², gravity included) and angular velocity (rad/s),
    both in its own axes (SAE: x forward, y right, z down), from the MB state `x` and its
    derivative `dx`."""
    vx, r, phi, dphi, theta, dtheta, vy = x[3], x[5], x[6], x[7], x[8], x[9], x[10]
    # The acceleration of the centre of mass in the yawing road frame: the model's velocity
    # equations less their transport terms (dvx = ΣX/m + r·vy, dvy = ΣY/m − r·vx).
    a = np.array([dx[3] - r * vy, dx[10] + r * vx, dx[12]])
    f_road = a - np.array([0.0, 0.0, G])
    # Into the body's axes: the road frame turned by pitch θ (about y), then roll φ (about x).
    cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    f_body = (ry @ rx).T @ f_road
    # ZYX Euler rates (yaw rate r, pitch and roll rates) as body rates.
    w = np.array([dphi - r * st, dtheta * cp + r * sp * ct, r * cp * ct - dtheta * sp])
    return f_body, w


def drive(name: str, seconds: float | None = None, dt: float = 0.004) -> Dict[str, np.ndarray]:
    """Drive `name` (one of :data:`DRIVES`) for `seconds` (the drive's default if None) and
    return its vehicle motion every `dt` s (``t``, ``f``, ``omega``, regler's frame; ``f`` with
    gravity, as the CSV holds it), and the path driven (``x``, ``y``, SAE) and the model's
    ``roll``, ``pitch`` (rad) and ``speed`` (m/s), every millisecond."""
    seconds = length("drive", name, DRIVES, seconds, 1)
    speed, _, path, brake, _ = DRIVES[name]
    p, f_mb = vehicle()
    px, py = path()
    # The run-up: straight along the path's first direction (all begin along +x), settling.
    run_up = np.arange(-(SETTLE_S * speed + 10.0), 0.0, 0.25)
    px, py = np.concatenate([run_up, px]), np.concatenate([np.zeros(len(run_up)), py])
    x = initial_state(speed, p)
    x[0] = -SETTLE_S * speed
    lwb = p.a + p.b
    step, h, i_near = 0.001, 1e-4, 0
    u = [0.0, 0.0]

    def rhs(s: np.ndarray) -> np.ndarray:
        return np.array(f_mb(list(s), u, p))

    ts, fs, ws, track = [], [], [], []
    t = -SETTLE_S
    while t <= seconds + 1e-9:
        # The driver, once a millisecond: pure pursuit of the path, the speed held or braked.
        pos, psi, vx = x[0:2], x[4], x[3]
        window = slice(i_near, min(i_near + 400, len(px)))
        i_near += int(np.argmin((px[window] - pos[0]) ** 2 + (py[window] - pos[1]) ** 2))
        ahead = max(6.0, 0.8 * vx)
        j = min(i_near + int(ahead / 0.25), len(px) - 1)
        alpha = math.atan2(py[j] - pos[1], px[j] - pos[0]) - psi
        delta = math.atan2(2.0 * lwb * math.sin(alpha), ahead)
        u[0] = float(np.clip(20.0 * (delta - x[2]), p.steering.v_min, p.steering.v_max))
        a_cmd = brake(t, vx) if brake else None
        u[1] = float(np.clip(2.0 * (speed - vx), -3.0, 3.0)) if a_cmd is None else a_cmd
        if t > -0.5e-3:
            dx = rhs(x)
            f_b, w_b = body_motion(x, dx)
            ts.append(max(t, 0.0))
            fs.append(f_b)
            ws.append(w_b)
            track.append((x[0], x[1], x[6], x[8], math.hypot(x[3], x[10])))
        x, h = _advance(rhs, x, step, h)
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"the vehicle model diverged at {t:.3f} s of {name!r}")
        t += step
    f = np.array(fs) * FRD_TO_FLU
    w = np.array(ws) * FRD_TO_FLU
    m = to_grid(np.array(ts), f, w, dt, 0.0)
    tr = np.array(track)
    m.update({"x": tr[:, 0], "y": tr[:, 1], "roll": tr[:, 2], "pitch": tr[:, 3], "speed": tr[:, 4]})
    return m


if __name__ == "__main__":
    catalogue = {k: f"{v[4]} ({v[1]:.0f} s)" for k, v in DRIVES.items()}
    command_line("regler.sources.commonroad", "driven in commonroad-vehicle-models' multi-body model of a BMW 320i", catalogue, drive)
