"""Exported rollouts on disk (quadctl.runtime.export_cache): hits skip tracing, stale miss."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from quadctl.runtime import export_cache
from quadctl.runtime.export_cache import ExportedFunction


def _affine(x, y):
    return (2.0 * x + y["b"], x.sum())


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("QUADCTL_EXPORT", raising=False)
    return tmp_path / "export"


def _args():
    return np.arange(3.0), {"b": np.ones(3)}


def test_second_instance_loads_from_disk_and_agrees(cache):
    first = ExportedFunction(_affine, "affine", exportable=True)
    a = first(*_args())
    assert first.last == "exported" and len(list(cache.glob("*.bin"))) == 1
    again = ExportedFunction(_affine, "affine", exportable=True)  # as a fresh process would
    b = again(*_args())
    assert again.last == "disk"
    np.testing.assert_array_equal(a[0], [1.0, 3.0, 5.0])  # 2 x + 1
    assert float(b[1]) == 3.0
    for u, v in zip(a, b):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    again(*_args())
    assert again.last == "memory"


def test_changed_source_key_or_shape_misses(cache, monkeypatch):
    ExportedFunction(_affine, "affine", exportable=True)(*_args())
    other_key = ExportedFunction(_affine, "affine v2", exportable=True)
    other_key(*_args())
    assert other_key.last == "exported"  # another static key (config, controller): a miss
    longer = ExportedFunction(_affine, "affine", exportable=True)
    out = longer(np.arange(4.0), {"b": np.ones(4)})
    assert longer.last == "exported" and np.shape(out[0]) == (4,)
    monkeypatch.setattr(export_cache, "_source", ["another source tree"])
    changed = ExportedFunction(_affine, "affine", exportable=True)
    changed(*_args())
    assert changed.last == "exported"  # the package's source changed: never the old module


def test_corrupt_or_foreign_entry_is_traced_again(cache):
    ExportedFunction(_affine, "affine", exportable=True)(*_args())
    (entry,) = cache.glob("*.bin")
    data = bytearray(entry.read_bytes())
    data[-10] ^= 0xFF  # a damaged module: the checksum no longer matches
    entry.write_bytes(bytes(data))
    again = ExportedFunction(_affine, "affine", exportable=True)
    np.testing.assert_array_equal(np.asarray(again(*_args())[0]), [1.0, 3.0, 5.0])
    assert again.last == "exported"  # traced and rewritten
    entry.write_bytes(b"not an entry")
    third = ExportedFunction(_affine, "affine", exportable=True)
    np.testing.assert_array_equal(np.asarray(third(*_args())[0]), [1.0, 3.0, 5.0])
    assert third.last == "exported"


@dataclasses.dataclass
class _Foreign:  # a node type from outside quadctl: its code is not in the key
    v: np.ndarray


def test_what_the_source_does_not_cover_is_never_exported(cache):
    import jax

    jax.tree_util.register_dataclass(_Foreign, data_fields=["v"], meta_fields=[])
    f = ExportedFunction(lambda a: (a.v * 3.0,), "foreign", exportable=True)
    np.testing.assert_array_equal(np.asarray(f(_Foreign(np.ones(2)))[0]), [3.0, 3.0])
    assert f.last == "traced" and not list(cache.glob("*.bin"))
    g = ExportedFunction(_affine, "user law", exportable=False)
    g(*_args())
    assert g.last == "traced" and not list(cache.glob("*.bin"))


def test_a_user_controller_is_not_exported():
    from quadctl.controllers import get_controller
    from quadctl.sim.api import _single_run
    from quadctl.sim.config import SimConfig

    shipped = get_controller("pid")
    assert _single_run(shipped, SimConfig(duration=0.1), False).exportable
    mine = dataclasses.replace(shipped, name="my-pid")
    assert not _single_run(mine, SimConfig(duration=0.1), False).exportable
    replaced = dataclasses.replace(shipped, update=lambda *a, **k: shipped.update(*a, **k))
    assert not _single_run(replaced, SimConfig(duration=0.1), False).exportable


_RUN = """
import json, sys
import numpy as np
import quadctl
from quadctl.references import Figure8
from quadctl.sim import api
from quadctl.sim.config import SimConfig
cfg = SimConfig(duration=float(sys.argv[1]))
r = api.simulate("pid", Figure8(omega=np.float64(0.5)), config=cfg)
run = api._single_run(api.get_controller("pid"), cfg, False)
print(json.dumps({"how": run.last, "contract_traced": len(api._CONTRACT_CHECKED),
                  "pos": r.pos_E[-1].tolist(), "status": r.status_name}))
"""


def _fresh(tmp_path, duration: float, **env: str) -> dict:
    base = {k: v for k, v in os.environ.items() if k != "QUADCTL_CACHE_DIR"}
    out = subprocess.run(
        [sys.executable, "-c", _RUN, str(duration)],
        capture_output=True,
        text=True,
        env={**base, "QUADCTL_CACHE_DIR": str(tmp_path), **env},
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_fresh_process_with_a_filled_cache_runs_without_tracing(tmp_path):
    cold = _fresh(tmp_path, 0.2)
    warm = _fresh(tmp_path, 0.2)
    assert cold["how"] == "exported" and cold["contract_traced"] == 1
    assert warm["how"] == "disk" and warm["contract_traced"] == 0  # nothing traced
    assert warm["pos"] == cold["pos"] and warm["status"] == cold["status"]
    plain = _fresh(tmp_path, 0.2, QUADCTL_EXPORT="0")
    assert plain["how"] == "traced"
    np.testing.assert_allclose(plain["pos"], cold["pos"], rtol=0, atol=1e-12)
