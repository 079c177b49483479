"""Compare two campaign result stores run by run, bit for bit.

    python benchmarks/compare_campaign_stores.py OUT_A OUT_B

``OUT_A`` and ``OUT_B`` are ``quadctl campaign ... --out`` folders of the same campaign (for
example before and after a change that must not change any number). Every stored metric and
status (``runs/<run_id>/metrics.json``) and every logged array (``result.npz``) are compared
exactly: same type and value, same dtype, shape and bytes. The run keys are compared too,
but only reported: a key hashes quadctl's source, so editing it changes the key while the
numbers stay the same. A robustness campaign's Monte Carlo flights and fault-survival
flights are compared flight by flight (every metric, status, drawn parameter and batch
slot), in either store layout: the campaign store's records
(``montecarlo/<label>/<batch>/metrics.json``, ``faults/<label>/metrics.json``) or the
earlier files (``montecarlo/<label>/flights.jsonl``, ``montecarlo/faults.json``). Fields
that only one layout records are listed, not compared. Exit status 1 if anything differs.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

NOT_COMPARED = {"settings_key", "result_sha256", "metrics_sha256"}
"""Marker fields that hash inputs or the file itself (a re-saved .npz may differ in bytes)."""


def _flat(d: object, prefix: str = "") -> dict[str, object]:
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out |= _flat(v, f"{prefix}.{k}" if prefix else k)
        return out
    if isinstance(d, list):
        out = {}
        for i, v in enumerate(d):
            out |= _flat(v, f"{prefix}[{i}]")
        return out
    return {prefix: d}


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


_MAY_BE_INF = ("rms_error", "max_error", "saturation_time")


def _flight(rec: dict) -> dict:
    """Return a stored flight as flown (the campaign store writes an infinite error as null)."""
    return {k: (math.inf if k in _MAY_BE_INF and v is None else v) for k, v in rec.items()}


def montecarlo_flights(out: Path) -> dict[str, dict[int, dict]]:
    """Monte Carlo flights by label and draw index, from either store layout."""
    found: dict[str, dict[int, dict]] = {}
    root = out / "montecarlo"
    if not root.is_dir():
        return found
    for label_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        recs: list[dict] = []
        old = label_dir / "flights.jsonl"
        if old.is_file():
            recs = [json.loads(line) for line in old.read_text().splitlines() if line.strip()]
        for batch in sorted(p for p in label_dir.iterdir() if p.is_dir()):
            recs += json.loads((batch / "metrics.json").read_text())["flights"]
        found[label_dir.name] = {int(r["index"]): _flight(r) for r in recs}
    return found


def fault_flights(out: Path) -> dict[str, dict[str, dict]]:
    """Fault-survival flights by label and case, from either store layout."""
    found: dict[str, dict[str, dict]] = {}
    old = out / "montecarlo" / "faults.json"
    if old.is_file():
        for label, recs in json.loads(old.read_text())["flights"].items():
            found[label] = {r["case"]: _flight(r) for r in recs}
    root = out / "faults"
    if root.is_dir():
        for label_dir in sorted(p for p in root.iterdir() if p.is_dir()):
            recs = json.loads((label_dir / "metrics.json").read_text())["flights"]
            found[label_dir.name] = {r["case"]: _flight(r) for r in recs}
    return found


def _compare_records(
    what: str, a: dict[str, dict], b: dict[str, dict], diffs: list[str], only: set[str]
) -> int:
    """Compare records by label and id field by field; returns the values compared."""
    n = 0
    if sorted(a) != sorted(b):
        diffs.append(f"{what}: labels differ: {sorted(set(a) ^ set(b))}")
        return 0
    for label in a:
        if sorted(a[label]) != sorted(b[label]):
            diffs.append(f"{what} {label}: flights differ: {sorted(set(a[label]) ^ set(b[label]))}")
            continue
        for i in a[label]:
            fa, fb = _flat(a[label][i]), _flat(b[label][i])
            only.update(set(fa) ^ set(fb))
            for k in sorted(set(fa) & set(fb)):
                n += 1
                if not _same(fa[k], fb[k]):
                    diffs.append(f"{what} {label}:{i}: {k}: {fa[k]!r} != {fb[k]!r}")
    return n


def compare_robustness(out_a: Path, out_b: Path) -> list[str]:
    """Compare the Monte Carlo and fault-survival flights of two stores (either layout)."""
    diffs: list[str] = []
    only: set[str] = set()
    mc_a, mc_b = montecarlo_flights(out_a), montecarlo_flights(out_b)
    fa_a, fa_b = fault_flights(out_a), fault_flights(out_b)
    if not (mc_a or mc_b or fa_a or fa_b):
        return diffs
    n_mc = _compare_records("montecarlo", mc_a, mc_b, diffs, only)
    n_fa = _compare_records("faults", fa_a, fa_b, diffs, only)
    flights = sum(len(v) for v in mc_a.values())
    faults = sum(len(v) for v in fa_a.values())
    print(
        f"robustness: {flights} Monte Carlo flights ({n_mc} values), {faults} fault flights "
        f"({n_fa} values): {'bit-identical' if not diffs else f'{len(diffs)} differences'}"
        + (f"; recorded in one layout only: {sorted(only)}" if only else "")
    )
    return diffs


def compare(out_a: Path, out_b: Path) -> list[str]:
    runs_a, runs_b = out_a / "runs", out_b / "runs"
    names_a = sorted(p.name for p in runs_a.iterdir())
    names_b = sorted(p.name for p in runs_b.iterdir())
    if names_a != names_b:
        return [f"run sets differ: {sorted(set(names_a) ^ set(names_b))}"]
    diffs, n_values, n_arrays, n_keys = [], 0, 0, 0
    for run in names_a:
        ma = json.loads((runs_a / run / "metrics.json").read_text())
        mb = json.loads((runs_b / run / "metrics.json").read_text())
        fa, fb = _flat(ma), _flat(mb)
        for k in sorted((set(fa) | set(fb)) - NOT_COMPARED):
            n_values += 1
            if not _same(fa.get(k, "<missing>"), fb.get(k, "<missing>")):
                diffs.append(f"{run}: metric {k}: {fa.get(k)!r} != {fb.get(k)!r}")
        n_keys += ma.get("settings_key") != mb.get("settings_key")
        if ma.get("status") == "error":
            continue
        with np.load(runs_a / run / "result.npz") as za, np.load(runs_b / run / "result.npz") as zb:
            if sorted(za.files) != sorted(zb.files):
                diffs.append(f"{run}: result.npz holds other arrays")
                continue
            for k in za.files:
                x, y = za[k], zb[k]
                if k == "meta_json":
                    if json.loads(str(x)) != json.loads(str(y)):
                        diffs.append(f"{run}: settings (meta) differ")
                    continue
                n_arrays += 1
                if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                    diffs.append(f"{run}: array {k} differs")
    print(
        f"{len(names_a)} runs, {n_values} metric values and statuses, {n_arrays} logged arrays: "
        f"{'bit-identical' if not diffs else f'{len(diffs)} differences'}"
        f"; run keys differ for {n_keys} runs"
    )
    return diffs


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    diffs = compare(Path(sys.argv[1]), Path(sys.argv[2]))
    diffs += compare_robustness(Path(sys.argv[1]), Path(sys.argv[2]))
    for d in diffs[:50]:
        print(d)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
