"""regler against Pinocchio on this machine, in one run (figures for BENCHMARKS.md).

1. Batched FK + Jacobian from Python over 10⁵ configurations (regler's ``fk_jacobian``, one call) against a
   Python loop of ``pin.computeFrameJacobian`` (which computes FK too) and ``oMf``.
2. The overhead of one Python ``Controller.cycle()`` call (its time minus the Rust cycle's).
3. Rust FK + Jacobian (``cargo bench -p regler --bench fk_loop``) against Pinocchio's C++
   ``computeFrameJacobian`` (``pinocchio_fkj.cpp``, built here against the ``pin`` wheel's
   headers and libraries), both timing one plain loop over the same configurations file.

Run from the repository with the test environment active (``./test.sh`` makes ``.venv``):

    .venv/bin/pip install -r python/bench/requirements.txt
    .venv/bin/python python/bench/pinocchio_bench.py
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

import regler

REPO = pathlib.Path(__file__).resolve().parents[2]
URDF = REPO / "models" / "kr500.urdf"


def best_of(f, repeats: int = 5) -> float:
    """Smallest wall time of `repeats` calls (s)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def configurations(m: regler.Model, n: int) -> np.ndarray:
    r = m.ranges
    return np.random.default_rng(0).uniform(r[:, 0], r[:, 1], (n, 6))


def python_batched(m: regler.Model) -> None:
    qs = configurations(m, 100_000)
    pm = pin.buildModelFromUrdf(str(URDF))
    pd = pm.createData()
    fid = pm.getFrameId("flange")

    def ours():
        m.fk_jacobian(qs, frame="flange")

    def theirs():
        for q in qs:
            pin.computeFrameJacobian(pm, pd, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            pd.oMf[fid].homogeneous

    t_ours = best_of(ours)
    t_pin = best_of(theirs, repeats=2)
    print(f"1. FK + J over 10⁵ configurations from Python: regler batched {t_ours * 1e3:.1f} ms "
          f"({t_ours * 1e10 / 1e5 / 10:.0f} ns per configuration, {os.cpu_count()} cores), "
          f"Pinocchio Python loop {t_pin * 1e3:.0f} ms: {t_pin / t_ours:.0f}× faster")


def cycle_overhead(m: regler.Model) -> None:
    c = regler.Controller(m)
    x, xd = regler.trajectory("eq12", np.array([0.0]))
    q = regler.simulate(duration=0.004)["start"]
    x, xd = x[0], xd[0]
    n = 20_000
    c.cycle(q, x, xd)

    def loop():
        for _ in range(n):
            c.cycle(q, x, xd)

    def loop_with_read():
        for _ in range(n):
            c.cycle(q, x, xd).q

    t = best_of(loop) / n
    t_read = best_of(loop_with_read) / n
    print(f"2. Controller.cycle() from Python: {t * 1e6:.2f} µs per call, {t_read * 1e6:.2f} µs reading .q as an array "
          f"(the Rust cycle alone: about 1 µs, BENCHMARKS.md)")


def cpp_against_rust(m: regler.Model) -> None:
    # pin lives in SITE/cmeel.prefix/lib/pythonX.Y/site-packages/pinocchio: the prefix above.
    prefix = next(p for p in pathlib.Path(pin.__file__).resolve().parents if p.name == "cmeel.prefix")
    inc = prefix / "include"
    with tempfile.TemporaryDirectory() as d:
        exe = pathlib.Path(d) / "pinocchio_fkj"
        cmd = [
            "g++", "-O3", "-DNDEBUG", "-std=c++17",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
            f"-I{inc}", f"-I{inc / 'eigen3'}", f"-I{inc / 'urdfdom_headers'}",
            str(pathlib.Path(__file__).with_name("pinocchio_fkj.cpp")), "-o", str(exe),
            f"-L{prefix / 'lib'}", "-lpinocchio_default", "-lpinocchio_parsers", f"-Wl,-rpath,{prefix / 'lib'}",
        ]
        subprocess.run(cmd, check=True)
        configs = pathlib.Path(d) / "q.txt"
        np.savetxt(configs, configurations(m, 1000), fmt="%.17g")
        for run in range(3):
            cpp = subprocess.run([str(exe), str(URDF), "flange", str(configs), "1000"], check=True, capture_output=True, text=True).stdout
            rust = subprocess.run(
                ["cargo", "bench", "-q", "-p", "regler", "--bench", "fk_loop"],
                cwd=REPO, check=True, capture_output=True, text=True,
                env={**os.environ, "REGLER_FK_CONFIGS": str(configs), "REGLER_FK_REPEATS": "1000"},
            ).stdout
            t_cpp = float(cpp.split()[0])
            t_rust = float(rust.split()[0])
            print(f"3. run {run + 1}: FK + flange Jacobian, one call: regler (Rust) {t_rust:.0f} ns, "
                  f"Pinocchio (C++) {t_cpp:.0f} ns: {t_rust / t_cpp:.2f}× Pinocchio's time")


def main() -> int:
    m = regler.Model.kr500()
    print(f"regler {regler.__version__}, Pinocchio {pin.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}")
    python_batched(m)
    cycle_overhead(m)
    cpp_against_rust(m)
    return 0


if __name__ == "__main__":
    sys.exit(main())
