"""Every URDF of example-robot-data that Pinocchio loads, read by regler as a new user would:
the chain of 6-8 movable joints that reaches deepest (else the longest chain) ends at the
flange. Where regler loads it, its FK and geometric Jacobian equal Pinocchio's to 1e-12 on
random configurations; where it does not, the refusal names the file and one of the reasons
regler documents (a joint count it does not run, a mimic joint, limits it cannot honour)."""

from __future__ import annotations

import importlib.metadata
import pathlib
import shutil

import numpy as np
import pinocchio as pin
import pytest

import regler
from conftest import random_configurations

TOL = 1e-12

# What a refusal may say: each a reason regler documents, not an accident of parsing.
REASONS = (
    "regler loads arms of 6, 7 or 8 joints",
    "regler does not couple joints",
    "a revolute joint needs lower < upper",
    "must be positive",
    "no joint leads to",
)


def urdfs() -> list[pathlib.Path]:
    files = importlib.metadata.files("example-robot-data") or []
    return sorted(pathlib.Path(f.locate()) for f in files if str(f).endswith(".urdf") and "/robots/" in str(f))


def chain(pm: pin.Model) -> tuple[str, list[int]]:
    """(flange body, its movable joints' ids): the deepest chain of 6-8 joints, else the longest."""
    bodies = [(len(pm.supports[f.parentJoint]) - 1, i, f.name, f.parentJoint) for i, f in enumerate(pm.frames) if f.type == pin.FrameType.BODY]
    fitting = [b for b in bodies if 6 <= b[0] <= 8]
    n, _, name, joint = max(fitting or bodies, key=lambda b: (b[0], -b[1]))
    return name, list(pm.supports[joint][1:])


def prismatic(pm: pin.Model, jid: int) -> bool:
    return pm.joints[jid].shortname().startswith("JointModelP")


def with_side_file(urdf: pathlib.Path, folder: pathlib.Path, pm: pin.Model, flange: str, joints: list[int]) -> pathlib.Path:
    """The URDF copied beside a side file: its flange, an assumed acceleration limit per joint
    (172°/s² or 3 m/s²: URDF 1.0 has none), no cabin offset."""
    target = folder / urdf.name
    shutil.copy(urdf, target)
    entries = "".join(
        f'\n[[joint]]\nname = "{pm.names[j]}"\n' + ("max_acceleration_m_s2 = 3\n" if prismatic(pm, j) else "max_acceleration_deg_s2 = 172\n")
        for j in joints
    )
    target.with_suffix(".regler.toml").write_text(f'name = "{urdf.stem}"\nflange_link = "{flange}"\n{entries}\n[tool]\norigin = [0, 0, 0]\n')
    return target


def compare(ours: regler.Model, urdf: pathlib.Path, flange: str) -> float:
    """Largest difference in FK and Jacobian (the other joints of Pinocchio's model held at
    their neutral values; a continuous joint is cos, sin there)."""
    pm = pin.buildModelFromUrdf(str(urdf))
    pd, fid = pm.createData(), pm.getFrameId(flange, pin.FrameType.BODY)
    ids = [pm.getJointId(n) for n in ours.joint_names]
    qs = random_configurations(ours, 100, 7)
    fk, jac = ours.fk(qs, frame="flange"), ours.jacobian(qs, frame="flange")
    worst = 0.0
    for i, q in enumerate(qs):
        pq = pin.neutral(pm)
        for k, jid in enumerate(ids):
            j = pm.joints[jid]
            pq[j.idx_q : j.idx_q + j.nq] = [np.cos(q[k]), np.sin(q[k])] if j.nq == 2 else [q[k]]
        pin.forwardKinematics(pm, pd, pq)
        pin.updateFramePlacements(pm, pd)
        full = pin.computeFrameJacobian(pm, pd, pq, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        j = full[:, [pm.joints[jid].idx_v for jid in ids]]
        worst = max(worst, np.abs(fk[i] - pd.oMf[fid].homogeneous).max(), np.abs(jac[i] - j).max())
    return worst


def test_every_example_robot_data_urdf_pinocchio_loads_matches_it_or_is_refused_by_name(tmp_path):
    loaded, refused = {}, {}
    for urdf in urdfs():
        try:
            pm = pin.buildModelFromUrdf(str(urdf))
        except Exception:  # noqa: BLE001 - Pinocchio's own refusals are out of scope
            continue
        flange, joints = chain(pm)
        folder = tmp_path / f"{urdf.parent.parent.name}-{urdf.stem}"
        folder.mkdir()
        target = with_side_file(urdf, folder, pm, flange, joints)
        try:
            ours = regler.Model.from_urdf(target)
        except regler.ReglerError as e:
            refused[urdf.name] = (urdf.stem, str(e))
            continue
        loaded[urdf.name] = compare(ours, target, flange)
    bad = {n: w for n, w in loaded.items() if not w <= TOL}
    assert not bad, f"FK or Jacobian differ from Pinocchio's: {bad}"
    for name, (stem, message) in refused.items():
        # The URDF or its side file, by path.
        assert message.startswith(str(tmp_path)) and stem in message.split(":")[0], f"{name}: the file is not named: {message}"
        assert any(r in message for r in REASONS), f"{name}: an undocumented refusal: {message}"
    # 44 of the 68 that Pinocchio loads (example-robot-data 4.x) load, among them every arm:
    # UR3/5/10, Panda, Kinova, xArm 7, Z1, SO-100, TIAGo's arm on its torso, Baxter, Talos.
    assert len(loaded) >= 40, f"only {len(loaded)} loaded: {sorted(loaded)}; refused: {refused}"
    for arm in ["ur5_robot.urdf", "ur10_robot.urdf", "panda.urdf", "kinova.urdf", "xarm7.urdf", "z1.urdf", "tiago_no_hand.urdf", "baxter.urdf", "talos_left_arm.urdf", "so100.urdf", "ur3_robot.urdf"]:
        assert arm in loaded, refused.get(arm)
