# ruff: noqa: E501  (Markdown table rows)
"""Peer benchmark: quadctl against RotorPy and crazyflow on matched work, side by side.

    .venv-bench/bin/python benchmarks/peers/run.py                # full run, about 40 min
    .venv-bench/bin/python benchmarks/peers/run.py --quick        # 1 round, fewer configs
    .venv-bench/bin/python benchmarks/peers/run.py --doc FILE    # also rewrite a record's tables

FILE is a dated record in benchmarks/results/ holding the results markers (docs/peers.md,
"Reproduce").

Run it with the bench venv (``pip install -e '.[bench]'`` into a venv of its own, see
docs/peers.md). Every measurement is a fresh process (``*_worker.py``), so peak memory is
per job and crazyflow is imported before scipy. Jobs run in rounds, each round alternating
which side goes first; every quadctl/peer ratio is taken within a round (paired) and the
table reports the median over rounds of those ratios, with the median absolute figures.

The XLA setting "small-loop" sets, for both quadctl and crazyflow (never one side only),
``XLA_FLAGS=--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000``:
XLA:CPU then compiles each whole while loop as one function instead of dispatching one
kernel per fused op per iteration. "stock" is XLA's default.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SMALL_LOOP = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
XLA = {"stock": "", "small-loop": SMALL_LOOP, "default": ""}
"""``default``: no XLA_FLAGS from the harness; quadctl's import applies its own setting."""


def focus_jobs() -> dict[str, dict]:
    """Return what users run, single vehicle, 1 kHz, 10 s: the API default against crazyflow."""
    single = {"kind": "single", "rate": 1000, "duration": 10, "repeats": 5}
    out = {
        "q-api-1000-10-default": {
            "worker": "quadctl",
            "spec": {**single, "kind": "api"},
            "xla": "default",
            "devices": 1,
        },
        "q-cf-1000-10-small-loop": {
            "worker": "quadctl",
            "spec": {**single, "vehicle": "crazyflow"},
            "xla": "small-loop",
            "devices": 1,
        },
    }
    # crazyflow as installed (stock XLA: its README sets no XLA option) and at its fastest
    # setting (the small-loop option quadctl applies on import), each driven both ways
    for x in ("stock", "small-loop"):
        out[f"cf-m64-1000-10-{x}"] = {
            "worker": "crazyflow",
            "spec": {**single, "model": "matched", "precision": "float64"},
            "xla": x,
            "devices": 1,
        }
        out[f"cf-step-1000-10-{x}"] = {
            "worker": "crazyflow",
            "spec": {**single, "model": "matched", "precision": "float64", "driver": "step"},
            "xla": x,
            "devices": 1,
        }
    return out


def jobs(quick: bool) -> dict[str, dict]:
    """Every job of one round: id -> {worker, spec, xla, devices}."""
    out: dict[str, dict] = dict(focus_jobs())
    rates = (1000,) if quick else (1000, 500)
    durs = (10,) if quick else (10, 60)
    xlas = ("stock", "small-loop")

    def add(jid: str, worker: str, spec: dict, xla: str = "stock", devices: int = 1) -> None:
        out[jid] = {"worker": worker, "spec": spec, "xla": xla, "devices": devices}

    for r in rates:
        for d in durs:
            single = {"kind": "single", "rate": r, "duration": d, "repeats": 5}
            add(f"rp-rk4-{r}-{d}", "rotorpy", {**single, "integrator": "rk4"})
            if d == 10:
                add(f"rp-rk45-{r}-{d}", "rotorpy", {**single, "integrator": "rk45"})
                add(
                    f"rp-sim-{r}-{d}",
                    "rotorpy",
                    {**single, "integrator": "rk4", "loop": "simulate"},
                )
            for x in xlas:
                add(f"q-rp-{r}-{d}-{x}", "quadctl", {**single, "vehicle": "rotorpy"}, x)
                add(f"q-cf-{r}-{d}-{x}", "quadctl", {**single, "vehicle": "crazyflow"}, x)
                add(
                    f"cf-m64-{r}-{d}-{x}",
                    "crazyflow",
                    {**single, "model": "matched", "precision": "float64"},
                    x,
                )
                if d == 10:
                    add(
                        f"cf-m32-{r}-{d}-{x}",
                        "crazyflow",
                        {**single, "model": "matched", "precision": "float32"},
                        x,
                    )
                    if r == 1000:
                        add(
                            f"cf-s64-{r}-{d}-{x}",
                            "crazyflow",
                            {**single, "model": "stock", "precision": "float64"},
                            x,
                        )
    sizes = (1, 100, 1000) if quick else (1, 100, 1000, 10000)
    for n in sizes:
        dur = 1.0 if n <= 1000 else 0.2
        batch = {"kind": "batch", "rate": 1000, "duration": dur, "N": n, "repeats": 2}
        for x in xlas:
            for dev in (1, 2) if n > 1 else (1,):
                add(
                    f"qb-{n}-{x}-{dev}",
                    "quadctl",
                    {**batch, "vehicle": "crazyflow", "devices": dev},
                    x,
                    dev,
                )
                add(
                    f"cfb64-{n}-{x}-{dev}",
                    "crazyflow",
                    {**batch, "model": "matched", "precision": "float64", "devices": dev},
                    x,
                    dev,
                )
                add(
                    f"cfb32-{n}-{x}-{dev}",
                    "crazyflow",
                    {**batch, "model": "matched", "precision": "float32", "devices": dev},
                    x,
                    dev,
                )
    return out


def run_job(job: dict) -> dict:
    """Run one job in a fresh process of this interpreter; its last stdout line is JSON."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    flags = [XLA[job["xla"]]] if XLA[job["xla"]] else []
    if job["devices"] > 1:
        flags.append(f"--xla_force_host_platform_device_count={job['devices']}")
    if flags:
        env["XLA_FLAGS"] = " ".join(flags)
    env["QUADCTL_HOST_DEVICES"] = str(job["devices"])  # quadctl's import adds no other devices
    if job["xla"] == "stock":
        env["QUADCTL_FAST_CPU_LOOPS"] = "0"  # stock means stock: quadctl's import leaves XLA alone
    env["JAX_COMPILATION_CACHE_DIR"] = ""  # compile time is measured: no persistent cache
    cmd = [sys.executable, str(HERE / f"{job['worker']}_worker.py"), json.dumps(job["spec"])]
    # outside the checkout: MuJoCo (under crazyflow) writes MUJOCO_LOG.TXT into the cwd
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def machine() -> dict:
    """Describe the machine this runs on and the commit."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass

    def git(*a: str) -> str:
        return subprocess.run(["git", *a], capture_output=True, text=True, cwd=ROOT).stdout.strip()

    versions = {}
    for mod in ("jax", "jaxlib", "numpy", "scipy", "rotorpy", "crazyflow"):
        try:
            from importlib.metadata import version

            versions[mod] = version(mod)
        except Exception:
            versions[mod] = "?"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "commit": git("rev-parse", "--short", "HEAD"),
        "dirty": bool(git("status", "--porcelain", "--", "src", "benchmarks/peers")),
        "versions": versions,
        "date": time.strftime("%Y-%m-%d %H:%M"),
    }


def med(xs: list[float]) -> float:
    """Median, NaN for an empty list."""
    return statistics.median(xs) if xs else float("nan")


class Results:
    """Per-job lists of results over rounds, and paired ratios."""

    def __init__(self, rounds: list[dict[str, dict]]) -> None:
        self.rounds = rounds

    def vals(self, jid: str, key: str) -> list[float]:
        """``key`` of job ``jid`` in every round where it ran."""
        return [r[jid][key] for r in self.rounds if jid in r and key in r[jid]]

    def m(self, jid: str, key: str) -> float:
        """Median of ``key`` over rounds."""
        return med(self.vals(jid, key))

    def ratio(self, a: str, b: str, key: str) -> float:
        """Median over rounds of ``a[key] / b[key]`` (paired within a round)."""
        xs = [
            r[a][key] / r[b][key]
            for r in self.rounds
            if a in r and b in r and key in r[a] and key in r[b]
        ]
        return med(xs)


def fmt(x: float, kind: str = "g") -> str:
    """Compact number formatting for the tables."""
    if x != x:  # NaN
        return "-"
    if kind == "s":
        return f"{x:.3g}"
    if kind == "mm":
        return f"{x * 1e3:.3g}"
    if kind == "x":
        return f"{x:.3g}x"
    return f"{x:.3g}"


def focus_table(res: Results) -> list[str]:
    """Return the single-vehicle rows of what users run (API default, crazyflow's own step())."""
    lines = [
        "### What users run: single vehicle, crazyflow's Crazyflie (matched), 1 kHz RK4, 10 s figure-8\n",
        "| quadctl | crazyflow | quadctl steps/s | crazyflow steps/s | **quadctl/crazyflow** | quadctl wall [s] | crazyflow wall [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    qs = [
        ("q-api-1000-10-default", "`simulate()` as the README shows (import defaults)"),
        ("q-cf-1000-10-small-loop", "compiled rollout, small-loop, log 100 Hz"),
    ]
    cs = [
        ("cf-step-1000-10-stock", "README loop: `state_control` + `step()`, stock XLA"),
        ("cf-step-1000-10-small-loop", "README loop: `state_control` + `step()`, small-loop"),
        ("cf-m64-1000-10-stock", "one jitted scan over its step function, stock XLA"),
        ("cf-m64-1000-10-small-loop", "one jitted scan over its step function, small-loop"),
    ]
    for q, ql in qs:
        for c, cl in cs:
            if res.vals(q, "steps_per_s") and res.vals(c, "steps_per_s"):
                lines.append(
                    f"| {ql} | {cl} | {fmt(res.m(q, 'steps_per_s'))} | {fmt(res.m(c, 'steps_per_s'))} | "
                    f"**{fmt(res.ratio(q, c, 'steps_per_s'), 'x')}** | {fmt(res.m(q, 'run_s'), 's')} | {fmt(res.m(c, 'run_s'), 's')} |"
                )
    return lines


def tables(res: Results, quick: bool, focus: bool = False) -> str:
    """Render the Markdown tables of docs/peers.md."""
    if focus:
        return "\n".join(focus_table(res)) + "\n"
    rates = (1000,) if quick else (1000, 500)
    durs = (10,) if quick else (10, 60)
    lines = focus_table(res) + [""]
    lines.append("### Single vehicle against RotorPy (RotorPy's Crazyflie)\n")
    lines.append(
        "| rate | flight | RotorPy variant | XLA (quadctl) | quadctl steps/s | RotorPy steps/s | **quadctl/RotorPy** | quadctl wall [s] | RotorPy wall [s] |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for r in rates:
        for d in durs:
            peers = [("rk4", "lean loop, RK4")] + (
                [("rk45", "lean loop, RK45 (default)"), ("sim", "simulate(), RK4")]
                if d == 10
                else []
            )
            for pk, plabel in peers:
                p = f"rp-{pk}-{r}-{d}"
                for x in ("stock", "small-loop"):
                    q = f"q-rp-{r}-{d}-{x}"
                    lines.append(
                        f"| {r} Hz | {d} s | {plabel} | {x} | {fmt(res.m(q, 'steps_per_s'))} | {fmt(res.m(p, 'steps_per_s'))} | "
                        f"**{fmt(res.ratio(q, p, 'steps_per_s'), 'x')}** | {fmt(res.m(q, 'run_s'), 's')} | {fmt(res.m(p, 'run_s'), 's')} |"
                    )
    lines.append(
        "\n### Single vehicle against crazyflow (crazyflow's Crazyflie cf2x_L250), RK4 on both sides\n"
    )
    lines.append(
        "| rate | flight | crazyflow variant | XLA (both) | quadctl steps/s | crazyflow steps/s | **quadctl/crazyflow** | quadctl wall [s] | crazyflow wall [s] |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for r in rates:
        for d in durs:
            for x in ("stock", "small-loop"):
                variants = [("m64", "matched model, float64")]
                if d == 10:
                    variants.append(("m32", "matched model, float32"))
                    if r == 1000:
                        variants.append(("s64", "stock model, float64"))
                q = f"q-cf-{r}-{d}-{x}"
                for pk, plabel in variants:
                    p = f"cf-{pk}-{r}-{d}-{x}"
                    lines.append(
                        f"| {r} Hz | {d} s | {plabel} | {x} | {fmt(res.m(q, 'steps_per_s'))} | {fmt(res.m(p, 'steps_per_s'))} | "
                        f"**{fmt(res.ratio(q, p, 'steps_per_s'), 'x')}** | {fmt(res.m(q, 'run_s'), 's')} | {fmt(res.m(p, 'run_s'), 's')} |"
                    )
    lines.append(
        "\n### Batch throughput (vehicle-steps/s), crazyflow's Crazyflie, 1 kHz RK4, figure-8\n"
    )
    lines.append(
        "| N | XLA (both) | host devices | quadctl (f64) | crazyflow (f64) | crazyflow (f32) | **quadctl/crazyflow f64** | **quadctl/crazyflow f32** | peak RSS quadctl / crazyflow f64 [MB] |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    sizes = (1, 100, 1000) if quick else (1, 100, 1000, 10000)
    for n in sizes:
        for x in ("stock", "small-loop"):
            for dev in (1, 2) if n > 1 else (1,):
                q, c64, c32 = f"qb-{n}-{x}-{dev}", f"cfb64-{n}-{x}-{dev}", f"cfb32-{n}-{x}-{dev}"
                lines.append(
                    f"| {n} | {x} | {dev} | {fmt(res.m(q, 'vehicle_steps_per_s'))} | {fmt(res.m(c64, 'vehicle_steps_per_s'))} | "
                    f"{fmt(res.m(c32, 'vehicle_steps_per_s'))} | **{fmt(res.ratio(q, c64, 'vehicle_steps_per_s'), 'x')}** | "
                    f"**{fmt(res.ratio(q, c32, 'vehicle_steps_per_s'), 'x')}** | {fmt(res.m(q, 'peak_rss_MB'), 's')} / {fmt(res.m(c64, 'peak_rss_MB'), 's')} |"
                )
    lines.append("\n### Set-up, compile, memory and tracking (1 kHz, 10 s figure-8, XLA stock)\n")
    lines.append(
        "| side | import [s] | set-up [s] | compile [s] | peak RSS [MB] | RMS error [mm] | peak error [mm] |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for label, jid in [
        ("quadctl, RotorPy's Crazyflie, RotorPy's SE3 gains", "q-rp-1000-10-stock"),
        ("RotorPy, lean loop, RK4", "rp-rk4-1000-10"),
        ("RotorPy, lean loop, RK45", "rp-rk45-1000-10"),
        ("RotorPy, simulate()", "rp-sim-1000-10"),
        ("quadctl, crazyflow's Crazyflie (matched), slow-motor gains", "q-cf-1000-10-stock"),
        ("crazyflow, matched model, Mellinger, float64", "cf-m64-1000-10-stock"),
        ("crazyflow, matched model, Mellinger, float32", "cf-m32-1000-10-stock"),
        ("crazyflow, stock model, Mellinger, float64", "cf-s64-1000-10-stock"),
    ]:
        lines.append(
            f"| {label} | {fmt(res.m(jid, 'import_s'), 's')} | {fmt(res.m(jid, 'setup_s'), 's')} | {fmt(res.m(jid, 'compile_s'), 's')} | "
            f"{fmt(res.m(jid, 'peak_rss_MB'), 's')} | {fmt(res.m(jid, 'err_rms_m'), 'mm')} | {fmt(res.m(jid, 'err_peak_m'), 'mm')} |"
        )
    if not quick:
        lines.append(
            "\nTracking over the 60 s flight at 1 kHz (RMS / peak, mm): "
            f"quadctl {fmt(res.m('q-rp-1000-60-stock', 'err_rms_m'), 'mm')} / {fmt(res.m('q-rp-1000-60-stock', 'err_peak_m'), 'mm')} "
            f"vs RotorPy {fmt(res.m('rp-rk4-1000-60', 'err_rms_m'), 'mm')} / {fmt(res.m('rp-rk4-1000-60', 'err_peak_m'), 'mm')}; "
            f"quadctl {fmt(res.m('q-cf-1000-60-stock', 'err_rms_m'), 'mm')} / {fmt(res.m('q-cf-1000-60-stock', 'err_peak_m'), 'mm')} "
            f"vs crazyflow {fmt(res.m('cf-m64-1000-60-stock', 'err_rms_m'), 'mm')} / {fmt(res.m('cf-m64-1000-60-stock', 'err_peak_m'), 'mm')}."
        )
    lines.append("\n### Targets, as measured in this run\n")
    lines.append("| target | XLA | measured (median paired ratio; worst row) | met |")
    lines.append("|---|---|---|---|")
    for x in ("stock", "small-loop"):
        rp = [
            res.ratio(f"q-rp-{r}-{d}-{x}", f"rp-rk4-{r}-{d}", "steps_per_s")
            for r in rates
            for d in durs
        ]
        cf = [
            res.ratio(f"q-cf-{r}-{d}-{x}", f"cf-m64-{r}-{d}-{x}", "steps_per_s")
            for r in rates
            for d in durs
        ]
        lines.append(
            f"| single vehicle >= 100x RotorPy (RK4, both rates, 10 and 60 s) | {x} | "
            f"{fmt(min(rp), 'x')} .. {fmt(max(rp), 'x')} | {'yes' if min(rp) >= 100 else 'no'} |"
        )
        lines.append(
            f"| single vehicle >= 2x crazyflow (matched, f64, RK4) | {x} | "
            f"{fmt(min(cf), 'x')} .. {fmt(max(cf), 'x')} | {'yes' if min(cf) >= 2 else 'no'} |"
        )
        nmax = sizes[-1]
        for dev in (1, 2):
            b64 = res.ratio(
                f"qb-{nmax}-{x}-{dev}", f"cfb64-{nmax}-{x}-{dev}", "vehicle_steps_per_s"
            )
            b32 = res.ratio(
                f"qb-{nmax}-{x}-{dev}", f"cfb32-{nmax}-{x}-{dev}", "vehicle_steps_per_s"
            )
            lines.append(
                f"| batch N = {nmax} >= crazyflow, {dev} host device(s) | {x} | "
                f"{fmt(b64, 'x')} (f64), {fmt(b32, 'x')} (f32) | "
                f"f64: {'yes' if b64 >= 1 else 'no'}, f32: {'yes' if b32 >= 1 else 'no'} |"
            )
    pairs = [(f"q-rp-{r}-{d}-stock", f"rp-rk4-{r}-{d}") for r in rates for d in durs]
    pairs += [(f"q-cf-{r}-{d}-stock", f"cf-m64-{r}-{d}-stock") for r in rates for d in durs]
    worse = [
        (q, p) for q, p in pairs for k in ("err_rms_m", "err_peak_m") if res.m(q, k) > res.m(p, k)
    ]
    rms_gain = min(res.m(p, "err_rms_m") / res.m(q, "err_rms_m") for q, p in pairs)
    lines.append(
        f"| tracking error no worse than the peer's (RMS and peak, every rate and length) | - | "
        f"quadctl's RMS error is {rms_gain:.3g}x smaller or better | {'yes' if not worse else 'no: ' + str(worse)} |"
    )
    bad = sorted(
        {
            j
            for r in res.rounds
            for j, v in r.items()
            if "error" in v or v.get("ok_fraction", 1.0) < 1.0
        }
    )
    if bad:
        lines.append(f"\nJobs that failed or did not fly the whole course: {', '.join(bad)}.")
    return "\n".join(lines) + "\n"


def write_doc(path: Path, text: str) -> None:
    """Replace the text between the result markers of ``path``."""
    begin, end = "<!-- peers-results:begin -->", "<!-- peers-results:end -->"
    doc = path.read_text()
    i, j = doc.index(begin) + len(begin), doc.index(end)
    path.write_text(doc[:i] + "\n" + text + doc[j:])


def main() -> None:
    """Run the rounds, print and store the results."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 kHz, 10 s, N <= 1000, one round")
    ap.add_argument("--out", default=str(HERE / "results.json"))
    ap.add_argument("--doc", default=None, help="Markdown file whose results section to rewrite")
    ap.add_argument("--from-json", default=None, help="re-render tables from a results file")
    ap.add_argument(
        "--focus",
        action="store_true",
        help="only what users run: the API default against crazyflow, single vehicle",
    )
    a = ap.parse_args()
    if a.from_json:
        data = json.loads(Path(a.from_json).read_text())
    else:
        rounds = 1 if a.quick else a.rounds
        todo = focus_jobs() if a.focus else jobs(a.quick)
        exe = Path(sys.executable)
        exe_s = str(exe.relative_to(ROOT)) if exe.is_relative_to(ROOT) else exe.name
        data = {
            "machine": machine(),
            "command": " ".join([exe_s] + sys.argv),
            "quick": a.quick,
            "focus": a.focus,
            "rounds": [],
        }
        ids = list(todo)
        for k in range(rounds):
            order = ids if k % 2 == 0 else list(reversed(ids))  # alternate who goes first
            res: dict[str, dict] = {}
            for jid in order:
                t0 = time.perf_counter()
                res[jid] = run_job(todo[jid])
                tag = res[jid].get("error", "")[:200].replace("\n", " ") or (
                    f"{res[jid]['steps_per_s']:.3g} steps/s, {res[jid]['vehicle_steps_per_s']:.3g} veh-steps/s, "
                    f"rms {res[jid]['err_rms_m'] * 1e3:.3g} mm"
                )
                print(
                    f"[round {k + 1}/{rounds}] {jid}: {tag} ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )
            data["rounds"].append(res)
            Path(a.out).write_text(json.dumps(data, indent=1))
    text = tables(Results(data["rounds"]), data["quick"], data.get("focus", False))
    m = data["machine"]
    head = (
        f"Commit `{m['commit']}`{' (with uncommitted changes)' if m['dirty'] else ''}, {m['date']}; "
        f"{m['cpu']}, {m['cores']} cores, Python {m['python']}; "
        + ", ".join(f"{k} {v}" for k, v in m["versions"].items())
        + f"; {len(data['rounds'])} round(s).\nCommand: `{data['command']}`\n\n"
    )
    print(head + text)
    if a.doc:
        write_doc(Path(a.doc), head + text)


if __name__ == "__main__":
    main()
