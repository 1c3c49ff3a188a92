"""FlightGear in front of the whole chain, headless, as a benchmark (not a CI test):

    fgfs (generic protocol regler.xml) -> regler cue --input --clock 0.004 -> regler serve
    -> regler emulate (the robot stand-in)

FlightGear flies a Cessna 172 at 3000 ft; after it has started, a scripted flight through its
telnet interface (an aileron doublet, an elevator doublet, a bank and back) for SECONDS; then
every process is stopped and the summary printed: samples received and their rate, poses
sent, the daemon's late replies and braking cycles, the cabin's tracking error and the
perceived-motion score of what the robot stand-in did, against FlightGear's samples as they
arrived (a second copy of the stream, time-stamped on arrival: where FlightGear stalls, its
pilot too sees the aircraft stand still); and, as anchors, the same samples cued offline:
the bound (the whole flight known), the joint-space MPC with 2 s of the future and without
it, the washout.

    python tools/flightgear/chain.py [--seconds 60] [--out out/flightgear]

Needs FlightGear (Debian `flightgear`, `fgfs` in /usr/games), `xvfb-run`, `dbus-run-session`,
the `regler` binary (target/release) and the Python package (numpy). Copies regler.xml into
FlightGear's Protocol folder (it must be writable). The daemon and the robot stand-in run
under SCHED_FIFO (`--rt-priority`, as on a real controller; needs root or CAP_SYS_NICE):
FlightGear's software rendering takes both cores of a small machine.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np

import regler

REPO = pathlib.Path(__file__).resolve().parents[2]
REGLER = REPO / "target" / "release" / "regler"
FG_ROOT = pathlib.Path("/usr/share/games/flightgear")
FGFS = shutil.which("fgfs") or "/usr/games/fgfs"
VEHICLE_PORT, TAP_PORT, TELNET_PORT = 59160, 59161, 5401


def tap(into: list, stop: threading.Event) -> None:
    """FlightGear's second copy of the stream, each datagram with its arrival (wall clock)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", TAP_PORT))
        s.settimeout(0.2)
        while not stop.is_set():
            try:
                data = s.recv(2048)
            except socket.timeout:
                continue
            into.append((time.time(), data.decode()))


def telnet(cmds: list[str]) -> None:
    """Send FlightGear's telnet (props) commands, e.g. `set /controls/flight/aileron 0.3`."""
    with socket.create_connection(("127.0.0.1", TELNET_PORT), timeout=5) as s:
        for c in cmds:
            s.sendall((c + "\r\n").encode())
        time.sleep(0.05)


def wait_for_samples(timeout: float) -> float:
    """Listen on the vehicle port until FlightGear's sim time runs (a datagram with t > 2 s);
    its sim time then."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", VEHICLE_PORT))
        s.settimeout(1.0)
        t0 = time.time()
        while time.time() - t0 < timeout:
            try:
                t = json.loads(s.recv(2048))["t"]
            except socket.timeout:
                continue
            if t > 2.0:
                return t
    sys.exit(f"FlightGear sent nothing usable in {timeout:.0f} s (see its log)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--out", default=str(REPO / "out" / "flightgear"))
    ap.add_argument("--summarize", action="store_true", help="only summarize the run already in --out")
    a = ap.parse_args()
    out = pathlib.Path(a.out)
    if a.summarize:
        summarize(out)
        return
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    shutil.copy(REPO / "tools" / "flightgear" / "regler.xml", FG_ROOT / "Protocol" / "regler.xml")
    taps: list = []
    tapping = threading.Event()
    tapper = threading.Thread(target=tap, args=(taps, tapping), daemon=True)
    tapper.start()
    logs = {n: open(out / f"{n}.log", "w") for n in ("fgfs", "serve", "emulate", "cue")}
    fg = subprocess.Popen(
        ["dbus-run-session", "--", "xvfb-run", "-a", "-s", "-screen 0 1024x768x24", FGFS, "--fdm=jsb", "--aircraft=c172p", "--in-air",
         "--altitude=3000", "--vc=100", "--disable-sound", "--disable-terrasync", f"--telnet={TELNET_PORT}",
         # Under Xvfb's software rendering FlightGear 2020.3 crashed 36 s in with its defaults
         # (twice); without AI, random scenery objects and clouds, and shaders at 0, it ran.
         "--disable-ai-models", "--disable-ai-traffic", "--disable-random-objects", "--disable-random-buildings",
         "--disable-random-vegetation", "--disable-clouds", "--disable-splash-screen", "--disable-real-weather-fetch",
         "--prop:/sim/rendering/texture-compression=off", "--prop:/sim/rendering/shaders/quality-level=0",
         f"--generic=socket,out,50,127.0.0.1,{VEHICLE_PORT},udp,regler", f"--generic=socket,out,50,127.0.0.1,{TAP_PORT},udp,regler"],
        stdout=logs["fgfs"], stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    sim_t0 = wait_for_samples(300.0)
    wall_t0 = time.time()
    serve = subprocess.Popen([str(REGLER), "serve", "--robot", "127.0.0.1", "--task", "6d", "--mode", "nullspace", "--rt-priority", "80", "--log", str(out / "daemon.csv")], stdout=logs["serve"], stderr=subprocess.STDOUT)
    time.sleep(0.5)
    # FlightGear's sim time when the robot stand-in starts its first cycle (it runs in real
    # time, as FlightGear's sim time does): the clock the perceived score aligns by.
    start = {"sim_t": sim_t0 + time.time() - wall_t0, "wall_t": time.time()}
    (out / "start.json").write_text(json.dumps(start))
    emulate = subprocess.Popen(
        [str(REGLER), "emulate", "--target", "127.0.0.1:59152", "--rt-priority", "70", "--duration", str(a.seconds + 5), "--log", str(out / "emulator.csv")],
        stdout=logs["emulate"], stderr=subprocess.STDOUT,
    )  # fmt: skip
    time.sleep(1.0)
    cue = subprocess.Popen(
        [str(REGLER), "cue", "--input", f"udp:{VEHICLE_PORT}", "--clock", "0.004", "--to", "127.0.0.1:59153", "--idle-exit", "10", "--out", str(out / "cue")],
        stdout=logs["cue"], stderr=subprocess.STDOUT,
    )  # fmt: skip
    # The scripted flight, on the wall clock from the start of the cueing.
    script = [
        (5.0, ["set /controls/flight/aileron 0.3"]),
        (6.0, ["set /controls/flight/aileron -0.3"]),
        (7.0, ["set /controls/flight/aileron 0"]),
        (15.0, ["set /controls/flight/elevator -0.15"]),
        (16.0, ["set /controls/flight/elevator 0.15"]),
        (17.0, ["set /controls/flight/elevator 0"]),
        (25.0, ["set /controls/flight/aileron 0.15"]),
        (28.0, ["set /controls/flight/aileron 0"]),
        (40.0, ["set /controls/flight/aileron -0.15"]),
        (43.0, ["set /controls/flight/aileron 0"]),
    ]
    t0 = time.time()
    for at, cmds in script:
        if at >= a.seconds:
            break
        time.sleep(max(0.0, at - (time.time() - t0)))
        telnet(cmds)
    time.sleep(max(0.0, a.seconds - (time.time() - t0)))
    os.killpg(fg.pid, signal.SIGTERM)
    cue.wait(timeout=30)
    emulate.wait(timeout=30)
    serve.send_signal(signal.SIGINT)
    serve.wait(timeout=30)
    tapping.set()
    tapper.join()
    (out / "taps.jsonl").write_text("".join(json.dumps({"wall": w, "sample": json.loads(d)}) + "\n" for w, d in taps))
    for f in logs.values():
        f.close()
    summarize(out)


def summarize(out: pathlib.Path) -> None:
    cue_text = (out / "cue.log").read_text()
    serve_text = (out / "serve.log").read_text()
    emulate_text = (out / "emulate.log").read_text()
    print("cue:", next((l for l in cue_text.splitlines() if "vehicle samples at" in l), cue_text[-400:]))
    print("serve:", "\n       ".join(l.strip() for l in serve_text.splitlines()[-6:]))
    print("emulate:", next((l for l in emulate_text.splitlines() if l.startswith("emulator:")), emulate_text[-300:]))
    d = np.genfromtxt(out / "daemon.csv", delimiter=",", names=True, dtype=None, encoding=None)
    e = np.genfromtxt(out / "emulator.csv", delimiter=",", names=True)
    # Tracking: the cabin (emulator) against the pose the daemon followed, at the same IPOC.
    desired = {int(i): (x, y, z) for i, x, y, z in zip(d["ipoc"], d["x_m"], d["y_m"], d["z_m"]) if np.isfinite(x)}
    pairs = [(k, np.linalg.norm(np.array([ex, ey, ez]) - desired[int(i)])) for k, (i, ex, ey, ez) in enumerate(zip(e["ipoc"], e["x_m"], e["y_m"], e["z_m"])) if int(i) in desired]
    # From the cycle the cabin first reaches its cue (the session eases it there from the
    # stand-in's start pose first).
    reached = next(k for k, x in pairs if x < 0.01)
    err = [x for k, x in pairs if k >= reached]
    braking = int(np.sum(d["braking"] != 0))
    print(
        f"cabin against the daemon's pose from cycle {reached} (its cue reached): max {1e3 * max(err):.1f} mm, p99 {1e3 * np.percentile(err, 99):.1f} mm over {len(err)} cycles; braking cycles {braking} of {len(d)}"
    )
    # Perceived: FlightGear's samples as they arrived (linear between arrivals) against the
    # stand-in's cycles on the same wall clock (cycle k at its start + 4 ms · k), from when
    # the cabin first reaches its cue (the session eases it there first) to the last sample.
    taps = [json.loads(l) for l in (out / "taps.jsonl").read_text().splitlines() if l.strip()]
    wall = np.array([x["wall"] for x in taps])
    acc = np.array([x["sample"]["acc"] for x in taps])
    om = np.array([x["sample"]["omega"] for x in taps])
    sim = np.array([x["sample"]["t"] for x in taps])
    path = np.column_stack([e[c] for c in ["x_m", "y_m", "z_m", "r_rad", "p_rad", "h_rad"]])
    start = json.loads((out / "start.json").read_text())
    grid = start["wall_t"] + 0.004 * e["k"]
    ok = (e["k"] >= reached) & (grid >= wall[0]) & (grid <= wall[-1])
    acc_g = np.column_stack([np.interp(grid[ok], wall, acc[:, i]) for i in range(3)])
    om_g = np.column_stack([np.interp(grid[ok], wall, om[:, i]) for i in range(3)])
    stalls = np.diff(wall)[np.diff(wall) > 1.0]
    print(f"FlightGear: {len(taps)} samples over {wall[-1] - wall[0]:.1f} s of wall time and {sim[-1] - sim[0]:.1f} s of its sim time; {len(stalls)} stalls over 1 s (longest {stalls.max() if len(stalls) else 0:.1f} s)")
    felt = regler.cue_score(acc_g, om_g, path[ok], 0.004)["combined"]
    print(f"perceived: {felt:.3f} (a still cabin 1, perfect 0), over {ok.sum() * 0.004:.1f} s")
    print("offline, the same samples over the same span:", offline(out, acc_g, om_g))


def offline(out: pathlib.Path, acc: np.ndarray, omega: np.ndarray) -> str:
    """What the live figure is up against: FlightGear's samples as scored above (linear
    between arrivals, every 4 ms), cued offline by `regler cue` with the whole flight known (the
    bound), with 2 s of it (the joint-space MPC), with none of it (as live, but with no stall
    and no gap between samples), and by the washout."""
    csv = out / "samples.csv"
    with open(csv, "w") as fh:
        fh.write("t_s,ax_m_s2,ay_m_s2,az_m_s2,wx_rad_s,wy_rad_s,wz_rad_s\n")
        for k in range(len(acc)):
            fh.write(",".join(f"{x:.6f}" for x in (k * 0.004, *acc[k], *omega[k])) + "\n")
    figures = {}
    for name, args in [("preview", ["--bound"]), ("none", ["--preview", "decaying"]), ("washout", ["--algorithm", "washout"])]:
        where = out / f"offline-{name}"
        r = subprocess.run([str(REGLER), "cue", "--vehicle", str(csv), *args, "--force", "--out", str(where)], capture_output=True, text=True)
        if r.returncode != 0:
            return f"regler cue failed: {r.stderr.strip()}"
        d = json.loads((where / "cue.json").read_text())
        figures[name] = d["score"]["combined"]
        if d.get("bound"):
            figures["bound"] = d["bound"]["combined"]
    return (
        f"the bound {figures['bound']:.3f}, the joint-space MPC with 2 s of the future {figures['preview']:.3f} "
        f"and without it {figures['none']:.3f}, the washout {figures['washout']:.3f}"
    )


if __name__ == "__main__":
    main()
