"""Fuzzing as tests: generated hostile files and command lines (fixed seed, bounded).

Loaders: 1,000 generated documents each for the vehicle, gains, campaign (with and without
robustness sections) and weights
loaders (``tests/fuzz_inputs.py``). Every one is either accepted (and then sound: finite
derived vehicle quantities, campaigns with runs) or refused with quadctl's own error type
in one line. Command line: 210 malformed invocations of ``quadctl.cli.main`` in this
process, each of which must end with a non-zero status and one line on stderr, without a
traceback, within a few seconds, and without writing anything outside ``--out``; a few
more run as real subprocesses. ``benchmarks/fuzz_inputs.py`` runs more by hand.
"""

from __future__ import annotations

import collections
import contextlib
import io
import os
import signal
import subprocess
import sys
from pathlib import Path

import fuzz_inputs as fz
import pytest
from hypothesis import HealthCheck, given, seed, settings

SEED = 20261215
DOCUMENTS = 1000
COMMANDS = 210


@pytest.mark.parametrize("kind", sorted(fz.STRATEGIES))
@pytest.mark.slow
def test_loader_fuzz_only_quadctl_errors(kind: str, tmp_path: Path) -> None:
    """1,000 documents per loader: no exception but quadctl's own, no unsound acceptance."""
    outcomes: collections.Counter = collections.Counter()
    examples: dict[str, bytes] = {}

    @seed(SEED)
    @settings(
        max_examples=DOCUMENTS,
        database=None,
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(data=fz.STRATEGIES[kind]())
    def run(data: bytes) -> None:
        outcome = fz.classify(kind, data, tmp_path)
        outcomes[outcome] += 1
        examples.setdefault(outcome, data)

    run()
    assert sum(outcomes.values()) >= DOCUMENTS
    bad = {k: v for k, v in outcomes.items() if k not in ("ok", "quadctl")}
    assert not bad, (
        f"{kind}: {dict(outcomes)}; first of each: { {k: examples[k][:200] for k in bad} }"
    )
    assert (
        outcomes["quadctl"] > DOCUMENTS // 2 and outcomes["ok"] > 0
    )  # the fuzzer reaches both sides


class _Hang(BaseException):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Hang


def _invoke(argv: list[str], seconds: int = 20) -> tuple[int | str, str]:
    from quadctl.cli import main

    err, out = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc: int | str = main(argv)
    except _Hang:
        rc = "hang"
    except SystemExit as exc:
        rc = f"SystemExit({exc.code})"
    except BaseException as exc:  # what the fuzzer counts
        rc = f"traceback: {type(exc).__name__}: {exc}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, err.getvalue()


def _tree(root: Path) -> set[str]:
    return {str(p) for p in root.rglob("*")}


@pytest.mark.slow
def test_cli_fuzz_one_line_errors_nothing_outside_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """210 malformed invocations: each refused (status 2) in one line, fast, writing nothing."""
    root = tmp_path / "fuzz"
    work = root / "cwd" / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv(
        "QUADCTL_CACHE_DIR", os.environ.get("QUADCTL_TEST_JAX_CACHE", str(tmp_path / "cache"))
    )
    argvs: list[list[str]] = []

    @seed(SEED)
    @settings(
        max_examples=COMMANDS,
        database=None,
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(argv=fz.bad_command_lines(root))
    def collect(argv: list[str]) -> None:
        argvs.append(argv)

    collect()
    assert len(argvs) >= 200
    fz.hostile_files(root / "files")
    defects = []
    before = _tree(root)
    allowed = str(root / "out")
    for argv in argvs:
        rc, err = _invoke(argv)
        after = _tree(root)
        outside = sorted(p for p in after - before if not p.startswith(allowed))
        lines = err.strip().splitlines()
        if rc != 2 or len(lines) != 1 or "Traceback" in err or "internal error" in err or outside:
            defects.append((argv[6:], rc, lines[-1][:160] if lines else "", outside[:2]))
        before = after
    assert not defects, f"{len(defects)} of {len(argvs)} invocations misbehaved: {defects[:8]}"


@pytest.mark.parametrize(
    "argv, match",
    [
        (["simulate", "--rate", "1e308"], "argument --rate: must be a number in [10, 100000] Hz"),
        (
            ["tune", "--controller", "backstepping", "--seed", "-1"],
            "argument --seed: must be an integer",
        ),
    ],
)
@pytest.mark.slow
def test_cli_subprocess_no_traceback(argv: list[str], match: str, tmp_path: Path) -> None:
    """The real command in a fresh process: one line on stderr, status 2, no traceback."""
    env = {
        **os.environ,
        "PYTHONPATH": str(Path(__file__).resolve().parent.parent / "src"),
        "QUADCTL_CACHE_DIR": str(tmp_path / "cache"),
    }
    p = subprocess.run(
        [sys.executable, "-m", "quadctl.cli", *argv, "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and match in lines[0], p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "o").exists()
