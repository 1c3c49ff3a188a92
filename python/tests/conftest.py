"""Shared fixtures of the Python tests: the repository, the `regler` command, the arms of
example-robot-data."""

from __future__ import annotations

import importlib.metadata
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import regler

REPO = pathlib.Path(__file__).resolve().parents[2]
MODELS = REPO / "models"


def regler_binary() -> pathlib.Path:
    """The `regler` command of this checkout (``cargo test --release``, which ./test.sh runs
    first, builds it; built here if it is missing)."""
    exe = REPO / "target" / "release" / "regler"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "regler-cli"], cwd=REPO, check=True)
    return exe


def example_robot_file(relative: str) -> pathlib.Path:
    """A file of the example-robot-data wheel (its robots/ folder), e.g. ur_description/urdf/ur5_robot.urdf."""
    for f in importlib.metadata.files("example-robot-data") or []:
        if str(f).endswith("example-robot-data/robots/" + relative):
            return pathlib.Path(f.locate())
    raise FileNotFoundError(f"example-robot-data has no robots/{relative}")


# Side file of the UR5: the flange is tool0, no cabin offset; accelerations are assumed
# (URDF 1.0 has none): 3 rad/s² ≈ 172°/s² on every joint.
UR5_SIDE = """
name = "UR5 (example-robot-data)"
flange_link = "tool0"
{joints}
[tool]
origin = [0, 0, 0]
"""
UR5_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def urdf_with_side(tmp_path_factory, relative: str, name: str, flange: str, joints: list) -> pathlib.Path:
    """A URDF of example-robot-data copied beside a regler side file (flange link, no cabin
    offset, an assumed acceleration limit of 172°/s² ≈ 3 rad/s² on every joint)."""
    d = tmp_path_factory.mktemp(pathlib.Path(relative).stem)
    urdf = d / pathlib.Path(relative).name
    shutil.copy(example_robot_file(relative), urdf)
    entries = "".join(f'\n[[joint]]\nname = "{n}"\nmax_acceleration_deg_s2 = 172\n' for n in joints)
    urdf.with_suffix(".regler.toml").write_text(f'name = "{name}"\nflange_link = "{flange}"\n{entries}\n[tool]\norigin = [0, 0, 0]\n')
    return urdf


@pytest.fixture(scope="session")
def panda_urdf(tmp_path_factory) -> pathlib.Path:
    """Franka Emika Panda, 7 revolute joints to panda_link8 (the fingers are not on the chain)."""
    return urdf_with_side(tmp_path_factory, "panda_description/urdf/panda.urdf", "Panda (example-robot-data)", "panda_link8", [f"panda_joint{i}" for i in range(1, 8)])


@pytest.fixture(scope="session")
def ur5_urdf(tmp_path_factory) -> pathlib.Path:
    """The UR5 URDF of example-robot-data, copied beside a regler side file."""
    d = tmp_path_factory.mktemp("ur5")
    urdf = d / "ur5_robot.urdf"
    shutil.copy(example_robot_file("ur_description/urdf/ur5_robot.urdf"), urdf)
    joints = "".join(f'\n[[joint]]\nname = "{n}"\nmax_acceleration_deg_s2 = 172\n' for n in UR5_JOINTS)
    (d / "ur5_robot.regler.toml").write_text(UR5_SIDE.format(joints=joints))
    return urdf


def random_configurations(model: regler.Model, n: int, seed: int) -> np.ndarray:
    """n configurations uniform in the model's ranges (±π where a joint has none)."""
    rng = np.random.default_rng(seed)
    r = model.ranges
    lo = np.where(np.isnan(r[:, 0]), -np.pi, r[:, 0])
    hi = np.where(np.isnan(r[:, 1]), np.pi, r[:, 1])
    return rng.uniform(lo, hi, size=(n, len(lo)))
