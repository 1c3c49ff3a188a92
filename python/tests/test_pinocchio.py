"""FK and the geometric Jacobian of every shipped model and of a UR5 from example-robot-data
against Pinocchio, on 1000 random configurations, to 1e-12."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import regler
from conftest import MODELS, random_configurations

TOL = 1e-12


def pinocchio_frame(urdf: str, flange: str, tool: np.ndarray, joints: list):
    """Pinocchio model (other joints than `joints` locked at 0, e.g. a gripper's fingers),
    data and the id of a frame at `tool` (m) in the flange link's frame."""
    model = pin.buildModelFromUrdf(urdf)
    locked = [model.getJointId(n) for n in model.names[1:] if n not in joints]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    fid = model.getFrameId(flange)
    f = model.frames[fid]
    placement = f.placement * pin.SE3(np.eye(3), tool)
    cabin = model.addFrame(pin.Frame("regler_tool", f.parentJoint, fid, placement, pin.FrameType.OP_FRAME))
    return model, model.createData(), fid, cabin


def compare(ours: regler.Model, urdf: str, flange: str, tool: np.ndarray, seed: int) -> float:
    pm, pd, flange_id, tool_id = pinocchio_frame(urdf, flange, tool, ours.joint_names)
    assert pm.nq == ours.n_joints, "one Pinocchio coordinate per joint (revolute and prismatic joints)"
    assert list(pm.names[1:]) == ours.joint_names
    qs = random_configurations(ours, 1000, seed)
    fk = {"flange": ours.fk(qs, frame="flange"), "tool": ours.fk(qs)}
    jac = {"flange": ours.jacobian(qs, frame="flange"), "tool": ours.jacobian(qs)}
    worst = 0.0
    for i, q in enumerate(qs):
        pin.forwardKinematics(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        for name, fid in (("flange", flange_id), ("tool", tool_id)):
            expected = pd.oMf[fid].homogeneous
            j = pin.computeFrameJacobian(pm, pd, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            worst = max(worst, np.abs(fk[name][i] - expected).max(), np.abs(jac[name][i] - j).max())
    return worst


def test_kr500_toml_model_equals_pinocchio_on_the_kr500_urdf():
    worst = compare(regler.Model.kr500(), str(MODELS / "kr500.urdf"), "flange", np.array([0, 0, 0.984]), 1)
    assert worst <= TOL, f"largest difference {worst:.3e}"


def test_kr500_urdf_model_equals_pinocchio():
    ours = regler.Model.from_urdf(MODELS / "kr500.urdf")
    worst = compare(ours, str(MODELS / "kr500.urdf"), "flange", np.array([0, 0, 0.984]), 2)
    assert worst <= TOL, f"largest difference {worst:.3e}"


def test_ur5_from_example_robot_data_equals_pinocchio(ur5_urdf):
    ours = regler.Model.from_urdf(ur5_urdf)
    assert ours.joint_names[0] == "shoulder_pan_joint"
    worst = compare(ours, str(ur5_urdf), "tool0", np.zeros(3), 3)
    assert worst <= TOL, f"largest difference {worst:.3e}"


def test_a_wrong_link_length_is_seen(tmp_path):
    """The comparison can fail: a KR 500 URDF with A2 moved by 1 mm differs by about 1e-3."""
    text = (MODELS / "kr500.urdf").read_text()
    shifted = text.replace('xyz="0.5 0 1.045"', 'xyz="0.501 0 1.045"', 1)
    assert shifted != text, "the A2 origin of models/kr500.urdf moved; update this test"
    urdf = tmp_path / "kr500.urdf"
    urdf.write_text(shifted)
    worst = compare(regler.Model.kr500(), str(urdf), "flange", np.array([0, 0, 0.984]), 4)
    assert 5e-4 < worst < 5e-3


def test_panda_with_seven_joints_equals_pinocchio(panda_urdf):
    ours = regler.Model.from_urdf(panda_urdf)
    assert ours.n_joints == 7 and ours.joint_names[-1] == "panda_joint7"
    worst = compare(ours, str(panda_urdf), "panda_link8", np.zeros(3), 5)
    assert worst <= TOL, f"largest difference {worst:.3e}"


def test_a_rail_equals_pinocchio(tmp_path):
    """The KR 500 URDF with A1 replaced by a prismatic rail along y: a sliding joint."""
    text = (MODELS / "kr500.urdf").read_text()
    a1 = text.index('<joint name="A1"')
    end = text.index("</joint>", a1) + len("</joint>")
    rail = ('<joint name="A1" type="prismatic"><parent link="base_link"/><child link="link_1"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-5" upper="5" velocity="1.5" effort="1000"/></joint>')
    urdf = tmp_path / "rail.urdf"
    urdf.write_text(text[:a1] + rail + text[end:])
    side = (MODELS / "kr500.regler.toml").read_text().replace('name = "A1"\nmax_acceleration_deg_s2 = 100', 'name = "A1"\nmax_acceleration_m_s2 = 1.2')
    (tmp_path / "rail.regler.toml").write_text(side)
    ours = regler.Model.from_urdf(urdf)
    assert ours.joint_kinds[0] == "prismatic" and list(ours.ranges[0]) == [-5.0, 5.0]
    worst = compare(ours, str(urdf), "flange", np.array([0, 0, 0.984]), 6)
    assert worst <= TOL, f"largest difference {worst:.3e}"


def test_seven_and_eight_joint_models_run_the_controller(panda_urdf):
    m = regler.Model.from_urdf(panda_urdf)
    with pytest.raises(ValueError, match=r"q must have shape \(7,\) or \(N, 7\)"):
        m.pose(np.zeros(6))
    # The 8-axis rail model through simulate and, cycle by cycle, through Controller: the same
    # set-points; eq. 12 followed to a hundredth of a millimetre inside every range.
    rail = regler.Model.from_urdf(MODELS / "kr500_rail.urdf")
    r = regler.simulate(rail, trajectory="eq12", duration=2.0)
    assert r["q_cmd"].shape == (500, 8) and r["start"].shape == (8,)
    assert r["summary"]["max_pos_error_after_1s"] < 1e-5
    assert rail.within_range(r["q_cmd"]).all()
    c = regler.Controller(rail)
    x_d, xd_d = regler.trajectory("eq12", r["t"])
    q = r["start"]
    for i in range(len(r["t"])):
        out = c.cycle(q, x_d[i], xd_d[i])
        assert np.array_equal(out.q, r["q_cmd"][i]), f"cycle {i}"
        q = out.q
    with pytest.raises(ValueError, match=r"q must have shape \(8,\)"):
        c.cycle(np.zeros(6), x_d[0])
    # The 7-joint Panda's objective gradient against central differences.
    q0 = np.array([0.1, -0.4, 0.2, -1.8, 0.1, 1.5, 0.3])
    v, g = m.objective("omega-prime", q0)
    h = 1e-6
    fd = np.array([(m.objective("omega-prime", q0 + h * e)[0] - m.objective("omega-prime", q0 - h * e)[0]) / (2 * h) for e in np.eye(7)])
    assert g.shape == (7,) and np.abs(g - fd).max() <= 1e-6 * max(1.0, np.abs(fd).max())
    # The start-pose search runs 6-joint arms (as the CLI's): it says so.
    with pytest.raises(regler.ReglerError, match="this model has 7 joints: .* startpose runs 6-joint arms"):
        regler.startpose(m)


def test_the_shipped_eight_axis_rail_model_equals_pinocchio():
    ours = regler.Model.from_urdf(MODELS / "kr500_rail.urdf")
    assert ours.n_joints == 8 and ours.joint_kinds[0] == "prismatic" and ours.joint_names[-1] == "C"
    worst = compare(ours, str(MODELS / "kr500_rail.urdf"), "cabin", np.array([0, 0, 0.984]), 7)
    assert worst <= TOL, f"largest difference {worst:.3e}"
    # At rail 0 and C 0 it is the KR 500.
    kr = regler.Model.kr500()
    q6 = np.radians([10, -70, 40, 5, 30, -20])
    assert np.allclose(ours.fk(np.r_[0.0, q6, 0.0]), kr.fk(q6), atol=1e-12)
