"""A campaign killed with SIGKILL leaves no worker, fork server or resource tracker behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc"),
    pytest.mark.slow,
]

SRC = str(Path(__file__).resolve().parent.parent / "src")

CHILD = {
    "drawing-pool": """
        from quadctl.campaigns.drawing import DrawingPool
        with DrawingPool(2) as pool:
            for _ in range(4):
                pool.submit(nap, 0.05)
            pool.drain()
            print("ready", flush=True)
            time.sleep(120)
    """,
    "jobs-pool": """
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        from quadctl.campaigns.drawing import exit_with_campaign
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(2, mp_context=ctx, initializer=exit_with_campaign,
                                 initargs=(os.getpid(),)) as pool:
            list(pool.map(nap, [0.05] * 4))
            print("ready", flush=True)
            time.sleep(120)
    """,
}


def _descendants(pid: int) -> set[int]:
    """Return every live process below ``pid`` (from the parent links in /proc)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_bytes()
            except OSError:
                continue
            fields = stat.rsplit(b")", 1)[1].split()
            if fields[0] != b"Z":
                parent[int(d.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    out = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_bytes().rsplit(b")", 1)[1].split()[0]
        except OSError:
            continue
        if state != b"Z":
            out.add(p)
    return out


@pytest.mark.parametrize("kind", sorted(CHILD))
def test_sigkilled_campaign_leaves_no_process(tmp_path, kind):
    script = tmp_path / "child.py"
    body = textwrap.indent(textwrap.dedent(CHILD[kind]), "    ")
    script.write_text(
        "import os, time\n\n\ndef nap(x):\n    time.sleep(x)\n    return x\n\n\n"
        f'if __name__ == "__main__":\n{body}'
    )
    env = {**os.environ, "PYTHONPATH": SRC}
    proc = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        below = _descendants(proc.pid)
        assert len(below) >= 2, below  # the workers (and fork server, resource tracker)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 20.0
    while _alive(below) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(below), f"left running after SIGKILL: {sorted(_alive(below))}"
