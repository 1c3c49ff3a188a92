"""The FlightGear generic protocol file tools/flightgear/regler.xml: each datagram FlightGear
would send from it (chunk format % (value × factor + offset), joined by var_separator, ended
by line_separator, as FlightGear's Docs/README.protocol describes) is regler's live vehicle
sample, converted from FlightGear's pilot accelerations (ft/s², body x forward, y right,
z down, gravity included: about (0, 0, -32.17) in level flight) and body rates; regler cue
takes it without a sequence number. FlightGear itself is not run here (1.3 GB)."""

from __future__ import annotations

import json
import math
import pathlib
import re
import socket
import subprocess
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import regler_binary
from regler.sources import jsbsim as js

PROTOCOL = pathlib.Path(__file__).resolve().parents[2] / "tools" / "flightgear" / "regler.xml"
G_FT = js.G / 0.3048


def datagram(props: dict) -> str:
    """The text FlightGear's generic protocol writes for `props` (property path -> value)."""
    out = ET.parse(PROTOCOL).getroot().find("generic/output")
    sep = out.findtext("var_separator")
    end = {"newline": "\n"}.get(out.findtext("line_separator"), out.findtext("line_separator"))
    parts = []
    for c in out.findall("chunk"):
        v = props[c.findtext("node")] * float(c.findtext("factor", "1")) + float(c.findtext("offset", "0"))
        parts.append(c.findtext("format") % v)
    return sep.join(parts) + end


def fg_properties(t: float, n_pilot, pqr) -> dict:
    """FlightGear's properties for JSBSim's specific force at the pilot (g, FRD) and rates."""
    return {
        "/sim/time/elapsed-sec": t,
        "/accelerations/pilot/x-accel-fps_sec": n_pilot[0] * G_FT,
        "/accelerations/pilot/y-accel-fps_sec": n_pilot[1] * G_FT,
        "/accelerations/pilot/z-accel-fps_sec": n_pilot[2] * G_FT,
        "/orientation/p-body": pqr[0],
        "/orientation/q-body": pqr[1],
        "/orientation/r-body": pqr[2],
    }


def test_a_datagram_is_regler_json_in_its_frame_and_units():
    # Level flight: no acceleration left once gravity is out.
    d = json.loads(datagram(fg_properties(12.5, [0.0, 0.0, -1.0], [0.0, 0.0, 0.0])))
    assert set(d) == {"t", "acc", "omega"} and d["t"] == 12.5
    assert np.allclose(d["acc"], 0.0, atol=1e-4) and np.allclose(d["omega"], 0.0)
    # A coordinated right turn banked 30° at 50 m/s: the same as regler.sources.jsbsim makes
    # of JSBSim's own properties (less gravity), to the protocol's printed digits.
    phi, v = math.radians(30), 50.0
    psidot = js.G * math.tan(phi) / v
    n, pqr = [0.01, 0.0, -1 / math.cos(phi)], [0.0, psidot * math.sin(phi), psidot * math.cos(phi)]
    d = json.loads(datagram(fg_properties(1.0, n, pqr)))
    f, w = js.to_vehicle_frame([n], [pqr])
    assert np.allclose(d["acc"], f[0] - [0, 0, js.G], atol=2e-5) and np.allclose(d["omega"], w[0], atol=2e-6)
    assert d["acc"][2] == pytest.approx(js.G * (1 / math.cos(phi) - 1), abs=1e-4) and d["omega"][2] < 0


def test_regler_cue_takes_the_datagrams_without_a_sequence_number():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.05)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    binary = regler_binary()
    cue = subprocess.Popen(
        [str(binary), "cue", "--input", f"udp:{port}", "--to", f"127.0.0.1:{rx.getsockname()[1]}", "--algorithm", "washout", "--clock", "0.004", "--idle-exit", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.3)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # 20 frames a second for 1 s of a level flight braking gently (FlightGear at its frame rate).
    got, t0, k = 0, time.time(), 0
    while time.time() - t0 < 1.0:
        if time.time() - t0 >= k * 0.05:
            tx.sendto(datagram(fg_properties(100.0 + k * 0.05, [-0.1, 0.0, -1.0], [0.0, 0.0, 0.0])).encode(), ("127.0.0.1", port))
            k += 1
        try:
            rx.recv(4096)
            got += 1
        except socket.timeout:
            pass
    out, err = cue.communicate(timeout=10)
    assert got > 150, f"{got} poses in 1 s\n{out}\n{err}"
    m = re.search(r"(\d+) vehicle samples at ([0-9.]+) Hz", out)
    assert m and int(m.group(1)) == k and 18.0 < float(m.group(2)) < 22.0, out
    assert "0 stale" in out and "0 invalid" in out, out
