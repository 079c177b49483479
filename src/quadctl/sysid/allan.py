"""IMU noise from the samples at rest: overlapping Allan deviation and its two numbers.

For a signal sampled every ``dt``, the overlapping Allan variance at ``tau = m dt`` is
(IEEE Std 952-1997, annex C; El-Sheimy, Hou & Niu 2008, eq. (8))::

    sigma^2(tau) = 1 / (2 tau^2 (N - 2m)) sum_k (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2

with ``theta`` the running integral of the signal. White noise of density ``N`` gives
``sigma(tau) = N / sqrt(tau)`` (slope -1/2), so ``N = sigma(tau) sqrt(tau)`` on that slope;
the flat floor gives the bias instability ``B = min sigma / 0.664`` (:func:`fit_noise`), over
the taus up to a tenth of the record (longer ones have too few independent averages).

The samples used are those before take-off (every motor off): the sensor's own noise. In
flight, propeller vibration adds to it; the preset says so.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from quadctl.flightlogs.align import rest_samples
from quadctl.flightlogs.record import FlightRecord

MIN_REST_S = 2.0
"""Shortest rest before take-off worth an Allan deviation [s]."""


def allan_deviation(x: np.ndarray, dt: float, taus: np.ndarray) -> np.ndarray:
    """Overlapping Allan deviation of ``x`` (N,) or (N, k) at ``taus`` [s] (module docstring)."""
    x = np.asarray(x, float)
    theta = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x, axis=0) * dt])
    out = []
    for tau in taus:
        m = max(1, int(round(tau / dt)))
        d = theta[2 * m :] - 2 * theta[m:-m] + theta[: -2 * m]
        out.append(np.sqrt(np.mean(d**2, axis=0) / (2 * (m * dt) ** 2)))
    return np.array(out)


@dataclasses.dataclass(frozen=True)
class NoiseFit:
    """White-noise density and bias instability of one sensor (3 axes)."""

    density: np.ndarray
    """N per axis [unit/sqrt(Hz)], (3,)."""
    bias_instability: np.ndarray
    """B per axis [unit], (3,)."""
    taus: np.ndarray
    sigma: np.ndarray
    """Allan deviation (len(taus), 3)."""


def fit_noise(x: np.ndarray, dt: float) -> NoiseFit:
    """Return N and (a bound on) B of a (N, 3) record at rest sampled every ``dt`` [s].

    ``N`` is the median of ``sigma(tau) sqrt(tau)`` over ``tau`` from 20 ms (or 10 samples)
    to a tenth of the record: below 20 ms the Crazyflie's on-board low-pass filters lower
    the deviation, so the white-noise slope starts there. ``B`` is the smallest deviation
    over that range / 0.664: an upper bound when the floor is not reached within it.
    """
    span = x.shape[0] * dt
    taus = np.unique(np.geomspace(dt, span / 10.0, 40).round(12))
    sigma = allan_deviation(x - x.mean(axis=0), dt, taus)
    white = taus >= max(0.02, 10 * dt)
    if white.sum() < 2:
        white = taus >= taus[len(taus) // 2]
    dens = np.median(sigma[white] * np.sqrt(taus[white])[:, None], axis=0)
    inst = sigma[white].min(axis=0) / 0.664
    return NoiseFit(dens, inst, taus, sigma)


@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """Gyro and accelerometer noise from the logs' rest samples."""

    gyro: NoiseFit
    """[rad/s/sqrt(Hz)], [rad/s]."""
    accel: NoiseFit
    """[m/s^2/sqrt(Hz)], [m/s^2]."""
    seconds: float
    """Rest time used [s]."""
    sources: tuple[str, ...]
    rate_hz: float


def imu_noise(records: list[FlightRecord]) -> ImuNoise | None:
    """Fit the IMU noise on the longest rest before take-off among ``records`` (None: none)."""
    best = None
    for r in records:
        if r.rate_B is None or r.specific_force_B is None:
            continue
        idx = rest_samples(r)
        if idx.size * r.dt >= MIN_REST_S and (best is None or idx.size * r.dt > best[1]):
            best = (r, idx.size * r.dt, idx)
    if best is None:
        return None
    r, seconds, idx = best
    return ImuNoise(
        gyro=fit_noise(r.rate_B[idx], r.dt),
        accel=fit_noise(r.specific_force_B[idx], r.dt),
        seconds=seconds,
        sources=(r.source,),
        rate_hz=1.0 / r.dt,
    )


def sensors_toml(noise: ImuNoise, name: str, template_text: str) -> str:
    """Return a sensors file: the template's, with the fitted gyro and accelerometer densities.

    The densities are the worst axis's. The bias at power-up and the bias random walks are
    the template's (a few seconds at rest cannot show them); the bias instability is said
    in the header.
    """
    g, a = noise.gyro, noise.accel
    head = [
        f"# {name}: IMU noise from {noise.seconds:.1f} s at rest before take-off "
        f"({', '.join(os.path.basename(x) for x in noise.sources)}, {noise.rate_hz:.0f} Hz), "
        "overlapping Allan deviation.",
        "# White-noise density per axis (x, y, z): gyro "
        + ", ".join(f"{v:.3g}" for v in g.density)
        + " rad/s/sqrt(Hz); accelerometer "
        + ", ".join(f"{v:.3g}" for v in a.density)
        + " m/s^2/sqrt(Hz). The worst axis is used below.",
        "# Bias instability (upper bound where the floor is not reached): gyro "
        + ", ".join(f"{v:.3g}" for v in g.bias_instability)
        + " rad/s; accelerometer "
        + ", ".join(f"{v:.3g}" for v in a.bias_instability)
        + " m/s^2.",
        "# At rest, motors off: in flight, propeller vibration adds to these densities.",
        "# Every other value is the template's (ASSUMED), as its own comments say.",
    ]
    body = []
    for line in template_text.splitlines():
        key = line.split("=")[0].strip()
        if key == "gyro_noise":
            line = f"gyro_noise = {g.density.max():.4g}   # rad/s/sqrt(Hz) (fitted at rest)"
        elif key == "accel_noise":
            line = f"accel_noise = {a.density.max():.4g}   # m/s^2/sqrt(Hz) (fitted at rest)"
        elif key == "description":
            line = f'description = "IMU noise fitted at rest ({name}); the rest as the template"'
        elif line.startswith("#"):
            line = "# (template) " + line.lstrip("# ")
        body.append(line)
    return "\n".join(head + body) + "\n"
