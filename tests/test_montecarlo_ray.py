"""The Ray backend flies the same flights as the local one, bit for bit (2 local workers)."""

from __future__ import annotations

import pytest
from test_montecarlo import _tiny

from quadctl.campaigns.montecarlo import run_montecarlo, stored_flights

ray = pytest.importorskip("ray")


def test_ray_equals_local_bit_for_bit(tmp_path):
    from quadctl.campaigns.montecarlo_ray import ray_runner

    spec = _tiny()
    run_montecarlo(spec, tmp_path / "local")  # also fills the compilation cache
    try:
        runner = ray_runner(workers=2)
        run_montecarlo(spec, tmp_path / "ray", runner=runner, parallel_batches=2)
    finally:
        ray.shutdown()
    a, _ = stored_flights(tmp_path / "local", spec, "geometric-pid")
    b, _ = stored_flights(tmp_path / "ray", spec, "geometric-pid")
    assert len(a) == 4 and a == b  # identical records: every float equal
