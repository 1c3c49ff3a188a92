"""How to bridge a simulator's frame rate to the cueing's 4 ms clock, measured offline.

A JSBSim flight (the truth, every 4 ms) is sampled as FlightGear delivered it under software
rendering (gaps between frames log-normal, median 237 ms, p99 538 ms: the chain's measured
figures); each way of turning those samples into a 4 ms input is cued by `regler cue` (the
joint-space MPC with the decaying prediction, as live: it sees no future) and the cabin's
actual path is scored against the truth. The truth itself cued the same way is the reference.

    python tools/flightgear/holds.py [--flights aileron-doublet,elevator-doublet] [--seeds 3]

Ways (all causal: each uses only the samples arrived by then):
  hold         the latest sample until the next (a staircase)
  ramp         from the input at a sample's arrival to the sample over the median gap, then hold
  delay-D      the samples' own timeline played D s late, linear between samples (the latest
               held where the next is later than D)
  extrapolate  the line through the last two samples, at most one median gap ahead
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import tempfile

import numpy as np

import regler
from regler.sources import jsbsim as js

REPO = pathlib.Path(__file__).resolve().parents[2]
REGLER = REPO / "target" / "release" / "regler"
DT = 0.004
MEDIAN_GAP, P99_GAP = 0.237, 0.538


def arrivals(duration: float, rng: np.random.Generator) -> np.ndarray:
    """Sample times over `duration` with the measured gap distribution (log-normal)."""
    sigma = np.log(P99_GAP / MEDIAN_GAP) / 2.326
    t, out = 0.0, [0.0]
    while t < duration:
        t += float(np.exp(np.log(MEDIAN_GAP) + sigma * rng.standard_normal()))
        out.append(t)
    return np.array(out[:-1])


def bridge(way: str, grid: np.ndarray, ts: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The 4 ms input (len(grid), k) of `way` from samples `values` (len(ts), k) taken (and
    arrived) at `ts`."""
    out = np.empty((len(grid), values.shape[1]))
    if way.startswith("delay-"):
        d = float(way.split("-", 1)[1])
        for k, tau in enumerate(grid):
            n = np.searchsorted(ts, tau, side="right")  # samples arrived by tau
            known_t, known_v = ts[:n], values[:n]
            play = tau - d
            out[k] = known_v[0] if play <= known_t[0] else np.array([np.interp(play, known_t, known_v[:, i]) for i in range(values.shape[1])])
        return out
    current = values[0].copy()
    start, ramp_from = 0.0, values[0].copy()
    for k, tau in enumerate(grid):
        n = np.searchsorted(ts, tau, side="right")
        last = n - 1
        if way == "hold":
            out[k] = values[last]
        elif way == "ramp":
            if tau - DT < ts[last] <= tau and last > 0:
                start, ramp_from = ts[last], current.copy()
            s = min(1.0, (tau - start) / MEDIAN_GAP) if last > 0 else 1.0
            current = ramp_from + s * (values[last] - ramp_from)
            out[k] = current
        elif way == "extrapolate":
            if last == 0:
                out[k] = values[0]
            else:
                rate = (values[last] - values[last - 1]) / (ts[last] - ts[last - 1])
                out[k] = values[last] + rate * min(tau - ts[last], MEDIAN_GAP)
        else:
            raise ValueError(way)
    return out


ALGORITHM = ["--preview", "decaying"]


def cued(f: np.ndarray, w: np.ndarray, work: pathlib.Path, name: str) -> np.ndarray:
    """`regler cue` (by default the joint-space MPC with the decaying prediction) of the
    input; the cabin's actual path (N, 6; m, rad)."""
    csv = work / f"{name}.csv"
    t = np.arange(len(f)) * DT
    js.write_csv({"t": t, "f": f, "omega": w}, str(csv))
    out = work / name
    r = subprocess.run([str(REGLER), "cue", "--vehicle", str(csv), *ALGORITHM, "--out", str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    cab = np.genfromtxt(out / "cabin.csv", delimiter=",", names=True)
    cols = ["actual_x_m", "actual_y_m", "actual_z_m", "actual_r_deg", "actual_p_deg", "actual_h_deg"]
    path = np.column_stack([cab[c] for c in cols])
    path[:, 3:] = np.radians(path[:, 3:])
    return path


def felt(less_g: np.ndarray, w: np.ndarray, path: np.ndarray) -> float:
    """The combined perceived score of `path` against the truth (over their common length:
    the washout's run has one cycle fewer)."""
    n = min(len(path), len(w))
    return regler.cue_score(less_g[:n], w[:n], path[:n], DT)["combined"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flights", default="aileron-doublet,elevator-doublet")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ways", default="hold,ramp,delay-0.3,delay-0.55,extrapolate")
    ap.add_argument("--washout", action="store_true", help="cue by the washout instead")
    a = ap.parse_args()
    if a.washout:
        ALGORITHM[:] = ["--algorithm", "washout"]
    ways = a.ways.split(",")
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(tmp)
        for flight in a.flights.split(","):
            truth = js.fly(flight, 20.0)
            f, w = truth["f"], truth["omega"]
            grid = truth["t"]
            less_g = f - np.array([0.0, 0.0, js.G])
            ref = felt(less_g, w, cued(f, w, work, f"{flight}-truth"))
            results.setdefault(flight, {})["every 4 ms (reference)"] = [ref]
            for seed in range(a.seeds):
                ts = arrivals(grid[-1], np.random.default_rng(seed))
                # FlightGear sends the state of its frame: the truth at the frame's time.
                idx = np.minimum(np.round(ts / DT).astype(int), len(grid) - 1)
                for way in ways:
                    fi = bridge(way, grid, ts, f[idx])
                    wi = bridge(way, grid, ts, w[idx])
                    s = felt(less_g, w, cued(fi, wi, work, f"{flight}-{way}-{seed}"))
                    results[flight].setdefault(way, []).append(s)
                    print(f"{flight} seed {seed} {way}: {s:.3f}", flush=True)
    print("\n| input to the cueing | " + " | ".join(results) + " |")
    print("|---|" + "---|" * len(results))
    for way in ["every 4 ms (reference)", *ways]:
        cells = [f"{np.mean(results[fl][way]):.3f}" + (f" ± {np.std(results[fl][way]):.3f}" if len(results[fl][way]) > 1 else "") for fl in results]
        print(f"| {way} | " + " | ".join(cells) + " |")
    print(json.dumps({fl: {k: list(map(float, v)) for k, v in r.items()} for fl, r in results.items()}))


if __name__ == "__main__":
    main()
