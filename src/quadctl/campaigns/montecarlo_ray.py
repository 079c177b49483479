"""Ray backend of the Monte Carlo campaigns (optional extra: ``pip install 'quadctl[ray]'``).

``ray_runner(address, workers)`` starts (or joins) a Ray cluster and ``workers`` actors;
each actor imports quadctl once and keeps its compiled rollouts (the ``compiled_rollout``
cache lives in the actor's process), so a batch after the first costs only its flight
time. The driver hands out whole batches and appends the returned flights to the same
campaign store as the local backend (:func:`quadctl.campaigns.montecarlo.run_montecarlo`);
a batch flies the same draws with the same seeds on either backend, so the stored flights
are identical (tested with a local two-worker cluster).

Pointing it at a real cluster: start Ray on the machines (``ray start --head`` on one,
``ray start --address HEAD:6379`` on the others), install quadctl on every node (same
version), then ``quadctl montecarlo SPEC --backend ray --address HEAD:6379 --workers N``.
Without ``--address`` a local cluster is started. The driver's persistent JAX compilation
cache folder is passed to the actors, so workers on a shared file system compile once.
"""

from __future__ import annotations

from typing import Any

from quadctl.campaigns.montecarlo import fly_batch
from quadctl.campaigns.spec import CampaignSpec
from quadctl.core.errors import QuadctlError


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise QuadctlError("the Ray backend needs Ray: pip install 'quadctl[ray]'") from None
    return ray


class _Flyer:
    """A Ray actor that flies batches and keeps its compiled functions."""

    def __init__(self, cache_dir: str | None) -> None:
        from quadctl.runtime.xla_flags import apply_on_import

        apply_on_import()  # XLA flags and host devices, as in the driver (before JAX starts)
        import jax

        jax.config.update("jax_enable_x64", True)
        if cache_dir:
            jax.config.update("jax_compilation_cache_dir", cache_dir)

    def fly(self, spec: CampaignSpec, label: str, indices: list[int]) -> list[dict[str, Any]]:
        """Fly one batch (:func:`quadctl.campaigns.montecarlo.fly_batch`)."""
        return fly_batch(spec, label, indices)


def ray_runner(address: str | None = None, workers: int = 2) -> Any:
    """Return a batch runner for :func:`run_montecarlo` backed by ``workers`` Ray actors.

    Raises
    ------
    QuadctlError
        If Ray is not installed or ``workers`` is below 1.
    """
    ray = _import_ray()
    if workers < 1:
        raise QuadctlError(f"--workers must be at least 1, got {workers}")
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    from quadctl.runtime.compilation_cache import enable_compilation_cache

    cache = enable_compilation_cache()  # the folder (set up now if nothing compiled yet)
    actor = ray.remote(num_cpus=1)(_Flyer)
    actors = [actor.remote(cache) for _ in range(workers)]

    def runner(
        spec: CampaignSpec, label: str, batches: list[list[int]]
    ) -> list[list[dict[str, Any]]]:
        futures = [
            actors[i % len(actors)].fly.remote(spec, label, b) for i, b in enumerate(batches)
        ]
        return ray.get(futures)

    return runner
