"""Type stubs of regler (units: m, rad, s; poses (x, y, z, r, p, h), ZYX Euler, base frame)."""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
PathArg = Union[str, PathLike[str]]

__version__: str

class ReglerError(ValueError):
    """An error of the Rust core (bad model file, option, trajectory); the message names the
    file, line and field."""

class Model:
    """A robot model (data only) of 6, 7 or 8 joints. Joint arrays are (n,) or (N, n), rad
    (m for a prismatic joint). The kinematics, objectives, Controller and simulate take
    every model; the experiments (startpose, amplitude, sweep) take 6-joint ones."""

    @staticmethod
    def kr500() -> Model:
        """The embedded KUKA KR 500."""
    @staticmethod
    def from_toml(path: PathArg) -> Model:
        """A regler TOML model file (format in models/kr500.toml)."""
    @staticmethod
    def from_urdf(path: PathArg, side: Optional[PathArg] = None) -> Model:
        """A URDF file with its side file (default NAME.regler.toml beside it)."""
    @property
    def name(self) -> str: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def joint_kinds(self) -> List[str]:
        """"revolute" or "prismatic" (a rail: its numbers in m, m/s, m/s²) per joint."""
    @property
    def ranges(self) -> Array:
        """(n, 2) operating ranges, rad; NaN where a joint has none."""
    @property
    def max_velocity(self) -> Array:
        """(n,) rad/s."""
    @property
    def max_acceleration(self) -> Array:
        """(n,) rad/s²."""
    @property
    def centres(self) -> Array:
        """(n,) range centres, rad."""
    def fk(self, q: ArrayLike, frame: str = "tool") -> Array:
        """(4, 4) homogeneous transform of "tool" (cabin point) or "flange" in the base frame
        (m); (N, 4, 4) for q of shape (N, n)."""
    def pose(self, q: ArrayLike) -> Array:
        """(6,) cabin pose (m, rad); (N, 6) for (N, n)."""
    def jacobian(self, q: ArrayLike, frame: str = "tool") -> Array:
        """(6, n) geometric Jacobian of the frame's origin, rows (v, ω) in the base frame
        (Pinocchio's LOCAL_WORLD_ALIGNED); (N, 6, n) for (N, n)."""
    def objective(
        self, name: str, q: ArrayLike, task: str = "5d", k1: Optional[float] = None, k2: Optional[float] = None
    ) -> Tuple[Any, Array]:
        """(value, gradient (n,) per rad) of none, omega, omega-nk, omega-prime, yoshikawa,
        centre, p or det; (values (N,), gradients (N, n)) for (N, n). NaN where q lies outside
        a range for the objectives of P (p, omega, omega-nk, omega-prime); k1 and k2 must be
        finite and positive (ValueError)."""
    def within_range(self, q: ArrayLike) -> Any:
        """bool, or (N,) bool array."""

class Cycle:
    """What one controller cycle returned."""

    @property
    def q(self) -> Array:
        """(n,) next joint set-point, rad, inside every limit."""
    @property
    def qd(self) -> Array:
        """(n,) set-point velocity, rad/s."""
    @property
    def pose(self) -> Array:
        """(6,) cabin pose at the fed-back q."""
    @property
    def error(self) -> Array:
        """(6,) task error (the task's rows first)."""
    @property
    def x_followed(self) -> Array:
        """(6,) desired pose after the cabin envelope."""
    @property
    def det(self) -> float: ...
    @property
    def p(self) -> float: ...
    @property
    def objective(self) -> float: ...
    @property
    def active(self) -> npt.NDArray[np.uint8]:
        """(n,) flags: 1 range, 2 velocity, 4 acceleration bound active."""
    @property
    def task_scale(self) -> float: ...
    @property
    def fault(self) -> Optional[str]:
        """"desired_not_finite", "measured_not_finite", "measured_far_outside" or None.

        Before any state (no reset, no valid cycle yet) a fed-back q with NaN or ∞, or more
        than 40° outside a range, has nothing to move from: no set-point (q all NaN)."""

class Controller:
    """A CLIK controller; options are the CLI's (objective, mode, task, k = 50 1/s, kg, kn, k1,
    k2, lambda_max, w0, sigma0, ts, integrate_from, solver, priorities). Pickles and deep-copies
    with its model, options and running state: the copy continues bit for bit."""

    def __init__(self, model: Optional[Model] = None, **config: Any) -> None: ...
    def cycle(self, q: ArrayLike, x_d: ArrayLike, xd_d: Optional[ArrayLike] = None) -> Cycle:
        """One cycle: fed-back q (rad), desired pose (m, rad) and rate (m/s, rad/s)."""
    def reset(self, q: ArrayLike) -> List[int]:
        """Start again at rest at q; returns the joints (0-based) outside their range, which
        the cycles ease in. A non-finite q, or one more than 40° outside a range, raises
        ValueError and leaves the controller as it was."""
    @property
    def options(self) -> Dict[str, Any]: ...

def simulate(model: Optional[Model] = None, **options: Any) -> Dict[str, Any]:
    """A run as `regler simulate` (trajectory="eq12", duration=20, plant="ideal", tau,
    dead_cycles, loop="closed", plus the controller options): numpy columns t, desired,
    actual, q, q_cmd, v_cmd, omega, omega_prime, det, pos_error, ang_error, task_scale,
    active, start, and the summary dict."""

def trajectory(name: str, t: ArrayLike) -> Tuple[Array, Array]:
    """Poses (N, 6) and rates (N, 6) of a named trajectory at times t (s)."""

def startpose(model: Optional[Model] = None, start: Union[str, Sequence[float], None] = None, max_iterations: int = 20000) -> Dict[str, Any]:
    """The paper's start-pose search from "wrist", "elbow" or six angles (rad)."""

def amplitude(
    model: Optional[Model] = None,
    axes: str = "x,y,z,r,p",
    frequency: float = 0.1,
    periods: float = 2.0,
    tol_mm: float = 5.0,
    tol_deg: float = 0.5,
    fixed_gains: bool = False,
    **control: Any,
) -> List[Dict[str, Any]]:
    """The amplitude table: one dict per (direction, objective) cell."""

def sweep_parameters() -> List[str]: ...
def sweep(
    grid: Mapping[str, Iterable[float]],
    model: Optional[Model] = None,
    client: Any = None,
    chunk: Optional[int] = None,
    **options: Any,
) -> Dict[str, Array]:
    """Simulate every grid cell, locally or on a dask.distributed Client."""

def vehicle_scenario(name: str, dt: float = 0.004) -> Dict[str, Array]:
    """A built-in vehicle motion (braking, lane-change, slalom, sweep, take-off): t (N,),
    acc (N, 3) m/s² without gravity, omega (N, 3) rad/s; vehicle frame x forward, y left, z up."""

def washout(acc: ArrayLike, omega: ArrayLike, dt: float = 0.004, **params: float) -> Array:
    """The classical washout: cabin poses (N, 6) around the paper's centre (WashoutParams
    fields as keyword arguments)."""

def mpc_cue(acc: ArrayLike, omega: ArrayLike, dt: float = 0.004, **params: float) -> Tuple[Array, Array]:
    """Model-predictive cueing: cabin poses (N, 6) and the solve time (s) of each QP step."""

def cue_score(acc: ArrayLike, omega: ArrayLike, poses: ArrayLike, dt: float = 0.004) -> Dict[str, Any]:
    """The perceived-motion score of cabin poses against the vehicle motion: combined and per
    channel (f_x, f_y, w_x, w_y, w_z)."""

def tune_washout(
    grid: Mapping[str, Iterable[float]],
    scenarios: Iterable[str] = ...,
    dt: float = 0.004,
    max_travel: float = 0.5,
    client: Any = None,
) -> Dict[str, Any]:
    """The washout parameters with the best mean score over the scenarios, locally or on Dask."""

def tune_mpc(
    grid: Mapping[str, Iterable[float]],
    scenarios: Iterable[str] = ...,
    dt: float = 0.004,
    max_travel: float = 0.5,
    client: Any = None,
) -> Dict[str, Any]:
    """The MPC weights with the best mean score over the scenarios, locally or on Dask."""
