"""The Python controller: same set-points as the CLI bit for bit, limits under hostile input,
errors that say what was wrong."""

from __future__ import annotations

import csv
import pickle
import subprocess

import numpy as np
import pytest

import regler
from conftest import MODELS, REPO, regler_binary


OPTIONS = dict(trajectory="eq10", duration=2.0, objective="omega-nk", k1=500.0, kg=0.2, k=40.0, solver="paper")
FLAGS = ["--trajectory", "eq10", "--duration", "2", "--objective", "omega-nk", "--k1", "500", "--kg", "0.2", "--k", "40", "--solver", "paper"]


def test_simulate_equals_the_cli_bit_for_bit(tmp_path):
    out = tmp_path / "run"
    subprocess.run([str(regler_binary()), "simulate", *FLAGS, "--exact", "--out", str(out), "--name", "run"], check=True, capture_output=True)
    with open(out / "run.csv") as f:
        rows = list(csv.DictReader(f))
    r = regler.simulate(**OPTIONS)
    assert len(rows) == len(r["t"]) == 500
    cli_q = np.array([[float(row[f"qcmd{i}_deg"]) for i in range(1, 7)] for row in rows])
    cli_x = np.array([[float(row[f"actual_{c}_m"]) for c in "xyz"] for row in rows])
    # The CLI writes degrees with f64::to_degrees (x · 57.29577951308232): the same product here.
    assert np.array_equal(cli_q, r["q_cmd"] * 57.29577951308232)
    assert np.array_equal(cli_x, r["actual"][:, :3])
    # And one cycle at a time through Controller: the same set-points again.
    c = regler.Controller(objective="omega-nk", k1=500.0, kg=0.2, k=40.0, solver="paper")
    x_d, xd_d = regler.trajectory("eq10", r["t"])
    assert np.array_equal(x_d, r["desired"])
    q = r["start"]
    for i in range(len(r["t"])):
        out_i = c.cycle(q, x_d[i], xd_d[i])
        assert np.array_equal(out_i.q, r["q_cmd"][i]), f"cycle {i}"
        q = out_i.q  # ideal plant: measured = commanded


def test_no_setpoint_breaks_a_limit_under_hostile_input():
    m = regler.Model.kr500()
    c = regler.Controller(m)
    rng = np.random.default_rng(5)
    ranges, vmax, amax = m.ranges, m.max_velocity, m.max_acceleration
    ts = 0.004
    q = np.radians([0, -60, 60, 0, 45, 0])
    last_q, last_v = q.copy(), np.zeros(6)
    for k in range(3000):
        kind = k % 4
        if kind == 0:  # far jumps, unreachable
            x = rng.uniform(-20, 20, 6)
        elif kind == 1:  # NaN and infinity
            x = np.array([np.nan, 1.0, np.inf, 0, 0, 0])
        else:  # near the paper's centre
            x = np.array([1.74, -0.01, 3.95, 0, 0, 0]) + rng.normal(0, 0.3, 6)
        out = c.cycle(q, x, rng.normal(0, 5, 6))
        qn, vn = out.q, out.qd
        assert np.all(np.isfinite(qn))
        assert np.all(qn >= ranges[:, 0] - 1e-9) and np.all(qn <= ranges[:, 1] + 1e-9)
        assert np.all(np.abs(vn) <= vmax * (1 + 1e-9))
        assert np.all(np.abs(vn - last_v) <= amax * ts * (1 + 1e-6) + 1e-12)
        if kind == 1:
            assert out.fault == "desired_not_finite"
        last_q, last_v, q = qn, vn, qn


def test_a_reset_or_a_first_cycle_it_cannot_start_from_gives_no_setpoint_and_no_jump():
    m = regler.Model.kr500()
    centre = np.array([1.74, -0.01, 3.95, 0, 0, 0])
    q0 = np.radians([0, -60, 60, 0, 45, 0])
    c = regler.Controller(m)
    # A reset refuses NaN, infinity and 1e300, naming the joint; the controller keeps no state.
    for bad in (np.nan, np.inf, 1e300):
        q = q0.copy()
        q[2] = bad
        with pytest.raises(ValueError, match="joint 3"):
            c.reset(q)
    # A first cycle from a NaN measurement: no set-point (NaN) and a fault, not a jump to the
    # model's centres; the next valid measurement starts the cycles at rest there.
    out = c.cycle(np.array([np.nan, 0, 0, 0, 0, 0]), centre)
    assert out.fault == "measured_not_finite" and np.all(np.isnan(out.q)) and np.all(out.qd == 0)
    far = q0.copy()
    far[1] = np.radians(200)
    out = c.cycle(far, centre)
    assert out.fault == "measured_far_outside" and np.all(np.isnan(out.q))
    out = c.cycle(q0, centre)
    assert out.fault is None
    assert np.all(np.abs(out.q - q0) <= m.max_velocity * 0.004 + 1e-12)
    # A start outside a range (A3 = 90°, KUKA's home: 12° above the KR 500 simulator's 78°) is
    # flagged and eased in within the limits; a refused reset leaves the state as it was.
    home = np.radians([0, -90, 90, 0, 0, 0])
    assert c.reset(home) == [2]
    before = c.cycle(home, centre).q
    with pytest.raises(ValueError):
        c.reset(np.full(6, np.nan))
    after = c.cycle(before, centre).q
    assert np.all(np.isfinite(after)) and np.all(np.abs(after - before) <= m.max_velocity * 0.004 + 1e-12)
    assert after[2] <= before[2] <= home[2]


def test_options_errors_name_what_was_wrong():
    with pytest.raises(TypeError, match=r"unexpected option `kk`; the options are: .*k1"):
        regler.Controller(kk=3)
    with pytest.raises(regler.ReglerError, match="solver: `fast` is not one of sns, paper"):
        regler.Controller(solver="fast")
    with pytest.raises(regler.ReglerError, match=r"K·Ts = 2.4 must lie in \(0, 2\)"):
        regler.Controller(k=600)
    with pytest.raises(ValueError, match="kg must be a finite number, got NaN"):
        regler.Controller(kg=float("nan"))
    with pytest.raises(regler.ReglerError, match="trajectory `eq99`"):
        regler.simulate(trajectory="eq99")
    with pytest.raises(ValueError, match=r"x_d must have shape \(6,\)"):
        regler.Controller().cycle(np.zeros(6), np.zeros(5))


def test_a_short_run_has_nothing_after_its_first_second_and_a_run_of_no_cycle_is_refused():
    s = regler.simulate(duration=0.5)["summary"]
    assert s["cycles"] == 125
    assert s["max_pos_error_after_1s"] is None and s["rms_pos_error_after_1s"] is None
    assert s["min_omega"] > 0 and s["max_pos_error"] >= 0
    with pytest.raises(regler.ReglerError, match="no cycle to run"):
        regler.simulate(duration=1e-9)
    # A sweep of short runs: NaN where a summary has None.
    r = regler.sweep({"k1": [1e3, 2e4]}, duration=0.5)
    assert np.isnan(r["max_pos_error_after_1s"]).all() and (r["cycles"] == 125).all()


def test_inputs_of_the_wrong_kind_are_refused_by_name():
    m = regler.Model.kr500()
    q = np.radians([0, -60, 60, 0, 30, 0])
    for bad, kind in [(np.zeros(6, dtype=bool), "bool"), ([0, None, 0, 0, 0, 0], "object"), (q + 0j, "complex"), (["0"] * 6, "<U1")]:
        with pytest.raises(TypeError, match=rf"(?s)expected real numbers \(int or float\), got an array of {kind}.*'q'"):
            m.pose(bad)
    with pytest.raises(TypeError, match="(?s)got an array of bool.*'q'"):
        regler.Controller(m).reset(np.ones(6, dtype=bool))
    assert np.allclose(m.pose([0, -1, 1, 0, 0, 0]), m.pose(np.array([0.0, -1.0, 1.0, 0.0, 0.0, 0.0])))  # ints are numbers
    with pytest.raises(ValueError, match=r"t must be a number or a 1-D array of times \(s\), got shape \[3, 2\]"):
        regler.trajectory("eq12", np.zeros((3, 2)))
    with pytest.raises(TypeError, match="grid parameter `k1`: expected a list or array of numbers, got str '12'"):
        regler.sweep({"k1": "12"})
    with pytest.raises(TypeError, match="grid parameter `k1`: expected numbers, got bool"):
        regler.sweep({"k1": [True, 2.0]})
    with pytest.raises(ValueError, match="chunk must be a positive whole number of cells, got -2"):
        regler.sweep({"k1": [1e3]}, client=object(), chunk=-2)
    with pytest.raises(TypeError, match=r"option `k`: invalid type: string \"fast\", expected f64"):
        regler.Controller(k="fast")
    with pytest.raises(TypeError, match="option `duration`"):
        regler.simulate(duration="long")


def test_bad_model_files_name_file_line_and_field(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (MODELS / "kr500.toml").read_text().replace("max_velocity_deg_s = 60", "max_velocity_deg_s = -60", 1)
    assert text != (MODELS / "kr500.toml").read_text(), "kr500.toml changed; update this test"
    bad.write_text(text)
    with pytest.raises(regler.ReglerError) as e:
        regler.Model.from_toml(bad)
    assert str(bad) in str(e.value) and "max_velocity_deg_s" in str(e.value)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((MODELS / "kr500.urdf").read_text().replace('<joint name="A3" type="revolute">', '<joint name="A3" type="screw">'))
    (tmp_path / "arm.regler.toml").write_text((MODELS / "kr500.regler.toml").read_text())
    with pytest.raises(regler.ReglerError, match="arm.urdf"):
        regler.Model.from_urdf(urdf)
    with pytest.raises(regler.ReglerError, match="cannot read"):
        regler.Model.from_toml(tmp_path / "missing.toml")


def test_models_pickle_as_their_text():
    for m in (regler.Model.kr500(), regler.Model.from_urdf(MODELS / "kr500.urdf"), regler.Model.from_toml(MODELS / "kr500.toml")):
        back = pickle.loads(pickle.dumps(m))
        q = np.radians([10, -50, 40, 5, 30, 20])
        assert back.name == m.name and np.array_equal(back.pose(q), m.pose(q))


def test_a_pickled_or_deep_copied_controller_continues_bit_for_bit():
    import copy

    rail = regler.Model.from_urdf(MODELS / "kr500_rail.urdf")
    for m, kw in [(None, dict(k=40.0, objective="omega-nk", k1=500.0)), (rail, dict(solver="sns"))]:
        c = regler.Controller(m, **kw)
        n = 6 if m is None else m.n_joints
        q = (regler.Model.kr500() if m is None else m).centres
        x = np.array([1.74, -0.01, 3.95, 0, 0, 0]) if m is None else m.pose(q)
        for _ in range(200):
            q = c.cycle(q, x + [0.2, 0.1, -0.1, 0.05, 0, 0]).q
        for twin in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
            assert twin.options == c.options
            a, b = q.copy(), q.copy()
            probe = copy.deepcopy(c)
            for _ in range(100):
                a = probe.cycle(a, x).q
                b = twin.cycle(b, x).q
                assert np.array_equal(a, b) and a.shape == (n,)
    # Before any cycle: no state, and the copy starts at its first measurement as the original.
    fresh = pickle.loads(pickle.dumps(regler.Controller()))
    q0 = np.radians([0, -60, 60, 0, 45, 0])
    assert np.array_equal(fresh.cycle(q0, [1.74, -0.01, 3.95, 0, 0, 0]).q, regler.Controller().cycle(q0, [1.74, -0.01, 3.95, 0, 0, 0]).q)


@pytest.mark.parametrize(
    "call",
    [
        "regler.simulate(duration=3000)",
        "regler.sweep({'k1': np.linspace(1e3, 2e4, 1000)})",
        "regler.Model.kr500().objective('omega-prime', np.tile(np.radians([0, -60, 60, 0, 30, 0]), (3_000_000, 1)))",
    ],
)
def test_ctrl_c_stops_a_long_call_at_once_with_keyboard_interrupt(call):
    import signal
    import sys
    import time

    # The call is the process's first array call (the numpy API is loaded at import). Python's
    # own Ctrl-C handler is installed first: a suite started in the background of a shell
    # without job control inherits SIGINT ignored, and then Python raises nothing by design.
    code = (
        "import signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"import regler, numpy as np, sys\nprint('go', flush=True)\n{call}\nprint('finished', flush=True)"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "go"
    time.sleep(1.0)
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, errors = p.communicate(timeout=30)
    took = time.monotonic() - sent
    assert "finished" not in out, "the call ran to its end"
    assert "KeyboardInterrupt" in errors and "PanicException" not in errors and "panicked" not in errors, errors
    assert took < 2.5, f"{took:.1f} s after Ctrl-C"
