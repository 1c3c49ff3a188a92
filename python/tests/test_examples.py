"""The shell examples of the README and the guides run as written: every block of `regler`
commands that needs no robot, no network peer and no file of the reader's own runs in a fresh
folder (the repository's models/ and tools/ beside it), line after line, and each line exits 0
and writes what its `--out` names. Lines that need a robot, FlightGear or a file the reader
brings are listed in ``NOT_OFFLINE`` with the reason, and a test checks that this list matches
the documents, so that a new example is run or said to be left out."""

from __future__ import annotations

import os
import pathlib
import re
import shlex
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import REPO, regler_binary

DOCUMENTS = ["README.md", *sorted(str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.md"))]

# What a line holds that makes it need more than this machine (each with why).
NOT_OFFLINE = {
    "ROBOT_IP": "a robot's address",
    "--pc-address IP ": "the reader's own PC address",
    "udp:": "a simulator sending vehicle motion",
    "fgfs": "FlightGear in front",
    "regler serve": "the daemon waits for a robot",
    "regler emulate": "the robot stand-in needs a daemon",
    "regler send-poses": "needs a daemon",
    "drive.csv": "the reader's own vehicle file",
    "./test.sh": "the test suite itself",
    "cp tools/flightgear": "writes into FlightGear's folder",
}


def shell_blocks():
    """(document, line, [command lines]) of every sh block, `cargo run --release -p regler-cli --`
    read as `regler`, comments and continuation lines joined."""
    for doc in DOCUMENTS:
        text = (REPO / doc).read_text()
        for m in re.finditer(r"^[ \t]*```(?:sh|bash)\n(.*?)^[ \t]*```", text, re.S | re.M):
            line = text[: m.start()].count("\n") + 2
            body = m.group(1).replace("\\\n", " ")
            cmds = []
            for raw in body.splitlines():
                cmd = re.sub(r"\s+#.*$", "", raw).strip()
                if cmd:
                    cmds.append(re.sub(r"^cargo run --release -p regler-cli -- ", "regler ", cmd))
            yield doc, line, cmds


def offline(cmd: str) -> bool:
    return cmd.startswith("regler ") and not any(k in cmd for k in NOT_OFFLINE)


def out_of(cmd: str):
    args = shlex.split(cmd)
    return args[args.index("--out") + 1] if "--out" in args else None


def read_later(cmds, i: int) -> bool:
    """Whether a line after line i reads what line i writes (its `--out` folder)."""
    out = out_of(cmds[i])
    return out is not None and any(re.search(re.escape(out) + r"(/|\s|$)", c) for c in cmds[i + 1 :])


def writes_for_later(cmds) -> bool:
    return any(read_later(cmds, i) for i in range(len(cmds)))


def to_run():
    """Per block, the offline lines it runs: a line an earlier block runs already is left out
    unless a later line of its own block reads what it writes (its `--out` folder)."""
    seen, blocks = set(), []
    for doc, line, cmds in shell_blocks():
        mine = []
        for i, c in enumerate(cmds):
            if not offline(c):
                continue
            if c not in seen or read_later(cmds, i):
                mine.append(c)
            seen.add(c)
        if mine:
            blocks.append((doc, line, mine))
    return blocks


BLOCKS = to_run()


def test_every_example_line_is_run_or_said_to_need_more():
    # Each line of every block is either run below or holds a NOT_OFFLINE marker; every
    # marker still occurs (a stale list hides nothing).
    used = set()
    for doc, line, cmds in shell_blocks():
        for c in cmds:
            hits = [k for k in NOT_OFFLINE if k in c]
            assert offline(c) or hits, f"{doc}:{line}: `{c}` is neither run nor listed as needing more"
            used.update(hits)
    assert used == set(NOT_OFFLINE), f"markers no example uses: {set(NOT_OFFLINE) - used}"
    ran = {c for _, _, cmds in BLOCKS for c in cmds}
    assert ran == {c for _, _, cmds in shell_blocks() for c in cmds if offline(c)}, "an offline line is run nowhere"
    assert len(ran) >= 15, ran


def realtime(cmds) -> bool:
    return any(c.startswith("regler demo") for c in cmds)


def run_block(cmds, folder: pathlib.Path):
    """Run a block's lines in order in `folder`; stop at the first that fails."""
    env = dict(os.environ, PATH=f"{regler_binary().parent}{os.pathsep}{os.environ['PATH']}")
    done = []
    for cmd in cmds:
        r = subprocess.run(shlex.split(cmd), cwd=folder, env=env, capture_output=True, text=True, timeout=300)
        done.append((cmd, r))
        if r.returncode != 0:
            break
    return done


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Every block run once: two at a time (most lines use one core), the real-time ones (the
    daemon and the robot stand-in over loopback) afterwards and alone."""
    folders = {b[:2]: tmp_path_factory.mktemp("example") for b in BLOCKS}
    for f in folders.values():
        for name in ["models", "tools"]:
            (f / name).symlink_to(REPO / name)
    with ThreadPoolExecutor(max_workers=2) as pool:
        # A block whose lines are independent runs them as separate jobs (in its folder).
        futures = {
            b[:2]: [pool.submit(run_block, b[2], folders[b[:2]])] if writes_for_later(b[2]) else [pool.submit(run_block, [c], folders[b[:2]]) for c in b[2]]
            for b in BLOCKS
            if not realtime(b[2])
        }
        results = {k: [x for f in fs for x in f.result()] for k, fs in futures.items()}
    for b in BLOCKS:
        if realtime(b[2]):
            results[b[:2]] = run_block(b[2], folders[b[:2]])
    return {k: (folders[k], v) for k, v in results.items()}


@pytest.mark.parametrize("doc,line,cmds", BLOCKS, ids=[f"{d}:{l}" for d, l, _ in BLOCKS])
def test_the_offline_shell_examples_run_as_written(doc, line, cmds, ran):
    folder, done = ran[(doc, line)]
    assert [c for c, _ in done] == cmds, f"{doc}:{line}: stopped after `{done[-1][0]}`:\n{done[-1][1].stderr[-2000:]}"
    for cmd, r in done:
        assert r.returncode == 0, f"{doc}:{line}: `{cmd}` exited {r.returncode}:\n{r.stderr[-2000:]}"
        args = shlex.split(cmd)
        if "--out" in args:
            out = folder / args[args.index("--out") + 1]
            assert out.is_dir() and any(out.iterdir()), f"{doc}:{line}: `{cmd}` wrote nothing to {out}"
        if cmd.startswith("regler view "):
            run = pathlib.Path(args[2])
            assert (folder / run.with_name(run.stem + "_view.html")).stat().st_size > 100_000
        if cmd.startswith("regler pose "):
            # docs/commands.md: "KUKA home: cabin at (1.815, 0, 3.384) m"
            assert re.search(r"1\.815.*0\.000.*3\.384", r.stdout), r.stdout
