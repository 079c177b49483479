"""Start-up of the ``quadctl`` commands that fly nothing, in CPU seconds (run by hand).

    python benchmarks/bench_startup.py --rounds 5                     # this checkout
    python benchmarks/bench_startup.py --rounds 5 --against OLD/src   # and another tree

Each measurement is a fresh process that does what the ``quadctl`` console script does
(``from quadctl.cli import main; sys.exit(main(argv))``), output discarded. Measured: the
child's CPU time (user + system, from ``resource.getrusage``; CPU rather than wall
because the machine may be shared) and its wall time, the median over ``--rounds``; and
whether the process imported JAX (a separate run that prints ``"jax" in sys.modules``).
The trees alternate per round. ``--json FILE`` also writes the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

COMMANDS: dict[str, list[str]] = {
    "import quadctl": [],
    "quadctl --help": ["--help"],
    "quadctl --version": ["--version"],
    "quadctl controllers": ["controllers"],
    "quadctl simulate --help": ["simulate", "--help"],
    "quadctl campaign --help": ["campaign", "--help"],
    "quadctl montecarlo --help": ["montecarlo", "--help"],
    "quadctl tune --help": ["tune", "--help"],
}
"""Label -> the command line after ``quadctl`` (``import quadctl``: the package alone)."""

CLI = "import sys\nfrom quadctl.cli import main\nrc = main(sys.argv[1:])\n"
JAX_PROBE = "print('jax' in sys.modules, file=sys.stderr)\n"


def _code(label: str, probe: bool) -> str:
    body = "import sys, quadctl\nrc = 0\n" if label == "import quadctl" else CLI
    return body + (JAX_PROBE if probe else "") + "sys.exit(rc)\n"


def _run(src: str, label: str, probe: bool = False) -> tuple[float, float, str]:
    """CPU [s], wall [s] and stderr of one fresh process."""
    env = {**os.environ, "PYTHONPATH": src, "QUADCTL_CACHE_DIR": "off"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _code(label, probe), *COMMANDS[label]],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{label} failed ({out.returncode}): {out.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, out.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--against", default=None, help="src folder of another quadctl tree")
    ap.add_argument("--json", default=None, help="also write the medians to this file")
    a = ap.parse_args()
    trees = {"this": str(HERE.parent / "src")}
    if a.against:
        trees["other"] = str(Path(a.against).resolve())
    samples: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for r in range(a.rounds):
        order = list(trees) if r % 2 == 0 else list(reversed(trees))
        for tree in order:
            for label in COMMANDS:
                cpu, wall, _ = _run(trees[tree], label)
                samples.setdefault((tree, label), []).append((cpu, wall))
    rows = []
    for (tree, label), s in samples.items():
        jax = _run(trees[tree], label, probe=True)[2].strip().splitlines()[-1] == "True"
        rows.append(
            {
                "tree": tree,
                "command": label,
                "cpu_s": statistics.median(c for c, _ in s),
                "wall_s": statistics.median(w for _, w in s),
                "imports_jax": jax,
            }
        )
    print(
        f"python {platform.python_version()}, {os.cpu_count()} cores, load "
        f"{os.getloadavg()[0]:.1f}, median of {a.rounds} fresh processes"
    )
    print(f"{'tree':6} {'command':28} {'CPU [s]':>8} {'wall [s]':>9}  JAX")
    for row in rows:
        print(
            f"{row['tree']:6} {row['command']:28} {row['cpu_s']:8.3f} {row['wall_s']:9.3f}  "
            f"{'yes' if row['imports_jax'] else 'no'}"
        )
    if a.json:
        Path(a.json).write_text(json.dumps({"load": os.getloadavg()[0], "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
