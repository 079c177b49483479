"""The report's drawing cost (run by hand): CPU time per run page and per scenario figure set.

    python benchmarks/bench_report_drawing.py OUT [--campaign thesis] [--rounds 3]
        [--against OLD/src]

``OUT`` is a folder a ``quadctl campaign`` filled (its ``runs/*/result.npz`` are read, never
written). Each round, in one process, draws every run's page files (``write_run_files``:
CSV, PNG, 3-D view) and every scenario's figures (``draw_scenario``) into a temporary copy
of the store, timing the CPU time of each (``time.process_time``): the figures of the first
round include each process's first figure of a layout. With ``--against OLD/src`` the same
is measured with that source tree in its own process, the two alternating round by round,
and the ratio new/old of the medians is printed: on a loaded machine the ratio is the
figure to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

_ROUND = r"""
import json, shutil, sys, time
from pathlib import Path
from quadctl.campaigns import load_campaign
from quadctl.campaigns.report import draw_scenario
from quadctl.campaigns.runpages import write_run_files
from quadctl.campaigns.store import load_run_metrics

src, dst, campaign = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
spec = load_campaign(campaign)
metrics = [m for m in load_run_metrics(src, spec) if m["status"] != "error"]
(dst / "figures").mkdir(parents=True, exist_ok=True)
for m in metrics:  # only the results: every drawn file is stale and drawn again
    (dst / "runs" / m["run_id"]).mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / "runs" / m["run_id"] / "result.npz", dst / "runs" / m["run_id"])
pages, figures = [], []
for m in metrics:
    c = time.process_time()
    write_run_files(dst, spec.vehicle, m["run_id"], m["controller"])
    pages.append(time.process_time() - c)
order = [c.label for c in spec.controllers]
for sid in spec.scenario_ids:
    ms = [m for m in metrics if m["scenario_id"] == sid]
    if ms:
        c = time.process_time()
        draw_scenario(ms[0]["scenario"], sid, ms, order, dst)
        figures.append(time.process_time() - c)
print(json.dumps({"pages": pages, "figures": figures}))
"""


def _round(src: str | None, out: str, campaign: str, tmp: str) -> dict[str, list[float]]:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    dst = tempfile.mkdtemp(dir=tmp)
    done = subprocess.run(
        [sys.executable, "-c", _ROUND, out, dst, campaign],
        check=True,
        env=env,
        capture_output=True,
        text=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    """Measure, then print the CPU time per run page and per scenario (medians)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("out", help="a campaign's output folder (read only)")
    ap.add_argument("--campaign", default="thesis")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--against", default=None, help="an older quadctl source tree (its src/)")
    a = ap.parse_args()
    sources = {"new": os.environ.get("PYTHONPATH") or None}
    if a.against:
        sources["old"] = os.path.abspath(a.against)
    got: dict[str, dict[str, list[float]]] = {k: {"page": [], "scenario": []} for k in sources}
    n = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.rounds):
            for tag in list(sources) if i % 2 == 0 else list(sources)[::-1]:
                r = _round(sources[tag], a.out, a.campaign, tmp)
                got[tag]["page"].append(statistics.median(r["pages"]))
                got[tag]["scenario"].append(statistics.median(r["figures"]))
                n = {"page": len(r["pages"]), "scenario": len(r["figures"])}
    load = os.getloadavg()
    print(
        f"campaign {a.campaign}: {n['page']} run pages, {n['scenario']} scenarios, "
        f"{a.rounds} round(s); load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    head = f"{'CPU time (median of the round medians)':42s} {'new':>8s}"
    if "old" in got:
        head += f" {'old':>8s} {'new/old':>8s}"
    print(head)
    for k, label in (("page", "per run page [s]"), ("scenario", "per scenario's figures [s]")):
        new = statistics.median(got["new"][k])
        line = f"{label:42s} {new:8.3f}"
        if "old" in got:
            old = statistics.median(got["old"][k])
            line += f" {old:8.3f} {new / old:8.2f}"
        print(line)


if __name__ == "__main__":
    main()
