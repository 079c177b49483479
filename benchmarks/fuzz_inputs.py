"""Fuzz the loaders and the command line by hand, with more examples than the tests.

    python benchmarks/fuzz_inputs.py [--documents 2000] [--commands 200] [--seed 0] [--timeout 20]

Loaders: ``--documents`` generated vehicle, gains, campaign and weights files each (the
strategies of ``tests/fuzz_inputs.py``), counted by outcome: accepted, refused with a
quadctl error, or a defect (another exception, an accepted vehicle with non-finite derived
quantities, an accepted campaign with zero runs). Command line: ``--commands`` malformed
invocations, each in a forked child of this process (so a hang is cut at ``--timeout``
seconds), counted as refused (non-zero status, one line on stderr), traceback, exit 0,
hang, or writing outside the folders they were given.
"""

from __future__ import annotations

import argparse
import collections
import io
import os
import select
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import fuzz_inputs as fz
from hypothesis import HealthCheck, given, seed, settings


def fuzz_loaders(n: int, seed_value: int) -> dict[str, collections.Counter]:
    """Outcome counts per loader over ``n`` generated documents each."""
    import warnings

    warnings.simplefilter("ignore")
    results = {}
    for kind, strat in fz.STRATEGIES.items():
        counts: collections.Counter = collections.Counter()
        with tempfile.TemporaryDirectory() as tmp:

            @seed(seed_value)
            @settings(
                max_examples=n,
                database=None,
                deadline=None,
                derandomize=False,
                suppress_health_check=list(HealthCheck),
            )
            @given(data=strat())
            def run(data: bytes) -> None:
                counts[fz.classify(kind, data, Path(tmp))] += 1

            run()
        results[kind] = counts
    return results


def _snapshot(root: Path) -> set[str]:
    return {str(p) for p in root.rglob("*")}


def run_forked(argv: list[str], timeout: float) -> tuple[str, int | None, str, float]:
    """Run ``quadctl.cli.main(argv)`` in a forked child; (outcome, status, stderr, seconds)."""
    r, w = os.pipe()
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # child
        os.close(r)
        err = io.StringIO()
        sys.stderr, sys.stdout = err, io.StringIO()
        rc = 0
        try:
            from quadctl.cli import main

            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:  # an escaping exception is a traceback
            import traceback

            err.write(traceback.format_exc())
            rc = 1
        os.write(w, f"{rc}\n".encode() + err.getvalue().encode(errors="replace")[:20000])
        os._exit(0)
    os.close(w)
    chunks = []
    deadline = t0 + timeout
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(r)
            return "hang", None, "", timeout
        ready, _, _ = select.select([r], [], [], left)
        if ready:
            b = os.read(r, 65536)
            if not b:
                break
            chunks.append(b)
    os.close(r)
    os.waitpid(pid, 0)
    text = b"".join(chunks).decode(errors="replace")
    head, _, err = text.partition("\n")
    rc = int(head) if head.strip().lstrip("-").isdigit() else None
    dt = time.perf_counter() - t0
    err = err.strip()
    if "Traceback" in err:
        return "traceback", rc, err, dt
    if rc == 0:
        return "exit 0", rc, err, dt
    if len(err.splitlines()) != 1:
        return "not one line", rc, err, dt
    return "refused", rc, err, dt


def fuzz_cli(n: int, seed_value: int, timeout: float) -> tuple[collections.Counter, list]:
    """Outcome counts over ``n`` malformed invocations, and examples of each defect."""
    counts: collections.Counter = collections.Counter()
    examples: list = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "fuzz"
        work = root / "cwd" / "a" / "b"
        work.mkdir(parents=True)
        os.chdir(work)
        argvs: list[list[str]] = []

        @seed(seed_value)
        @settings(
            max_examples=n, database=None, deadline=None, suppress_health_check=list(HealthCheck)
        )
        @given(argv=fz.bad_command_lines(root))
        def collect(argv: list[str]) -> None:
            argvs.append(argv)

        collect()
        fz.hostile_files(root / "files")
        before = _snapshot(root)
        allowed = str(root / "out")
        for argv in argvs[:n]:
            outcome, rc, err, dt = run_forked(argv, timeout)
            after = _snapshot(root)
            written = sorted(p for p in after - before if not p.startswith(allowed))
            if written:
                outcome = "wrote outside --out"
            counts[outcome] += 1
            if outcome != "refused":
                examples.append((outcome, argv, (err.splitlines() or [""])[-1][:200], written[:2]))
            before = after
    return counts, examples


def main() -> None:
    """Run both fuzzers and print the counts."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--documents", type=int, default=2000)
    ap.add_argument("--commands", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--skip-loaders", action="store_true")
    ap.add_argument("--skip-cli", action="store_true")
    a = ap.parse_args()
    if not a.skip_loaders:
        for kind, counts in fuzz_loaders(a.documents, a.seed).items():
            total = sum(counts.values())
            print(
                f"{kind}: {total} documents: "
                + ", ".join(f"{k} {v}" for k, v in counts.most_common())
            )
    if not a.skip_cli:
        counts, examples = fuzz_cli(a.commands, a.seed, a.timeout)
        print(
            f"cli: {sum(counts.values())} invocations: "
            + ", ".join(f"{k} {v}" for k, v in counts.most_common())
        )
        for ex in examples:
            print("  ", ex)


if __name__ == "__main__":
    main()
